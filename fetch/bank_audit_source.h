// An AuditSource over an audit bank directory (storage/bank.h), opened read-only: training
// straight from the bank files, without a server. Another process (`visa audit`, `visa serve`)
// may write the bank meanwhile: each BatchGet reads what is committed when it starts (commits
// of other processes are seen within storage::kChangeStampPeriod). It caches nothing; the
// AuditFetcher in front of it keeps misses for FetcherOptions::miss_lifetime.
//
//   StatusOr<std::unique_ptr<BankAuditSource>> s = BankAuditSource::Open("bank/");
//   AuditFetcher fetcher(std::move(s).value());
//
// Errors at Open: NOT_FOUND when nothing is there; INVALID_ARGUMENT saying what the path is
// when it is not a bank directory (an export, a crop manifest, one shard file:
// storage/audit_path.h); else the bank's. Thread safety:
// as storage::Bank, safe for concurrent BatchGet calls.
#ifndef VISA_FETCH_BANK_AUDIT_SOURCE_H_
#define VISA_FETCH_BANK_AUDIT_SOURCE_H_

#include <memory>
#include <string>

#include "fetch/audit_source.h"
#include "storage/bank.h"

namespace visa::fetch {

class BankAuditSource final : public AuditSource {
 public:
  static StatusOr<std::unique_ptr<BankAuditSource>> Open(const std::string& dir);
  Status BatchGet(const std::vector<std::string>& keys, std::vector<AuditRecord>* found) override;

 private:
  explicit BankAuditSource(std::unique_ptr<storage::Bank> bank) : bank_(std::move(bank)) {}
  std::unique_ptr<storage::Bank> bank_;
};

}  // namespace visa::fetch

#endif  // VISA_FETCH_BANK_AUDIT_SOURCE_H_

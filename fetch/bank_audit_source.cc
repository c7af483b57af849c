#include "fetch/bank_audit_source.h"

#include "storage/audit_path.h"

namespace visa::fetch {

StatusOr<std::unique_ptr<BankAuditSource>> BankAuditSource::Open(const std::string& dir) {
  VISA_RETURN_IF_ERROR(storage::CheckAuditPath(dir, storage::AuditPathKind::kBankDirectory));
  storage::BankOptions o;
  o.read_only = true;
  StatusOr<std::unique_ptr<storage::Bank>> bank = storage::Bank::Open(dir, o);
  if (!bank.ok()) return bank.status().WithContext(dir);
  return std::unique_ptr<BankAuditSource>(new BankAuditSource(std::move(bank).value()));
}

Status BankAuditSource::BatchGet(const std::vector<std::string>& keys,
                                 std::vector<AuditRecord>* found) {
  StatusOr<storage::BatchGetResult> r = bank_->BatchGet(keys);
  if (!r.ok()) return r.status();
  for (AuditRecord& rec : r->found) found->push_back(std::move(rec));
  return Status::Ok();
}

}  // namespace visa::fetch

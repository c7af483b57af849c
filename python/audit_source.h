// The audits a Python training loop reads: the trainer's AuditFetcher (LRU cache, negative
// caching, background prefetch; trainer/audit_fetcher.h) over an export (JSONL of
// AuditRecord), a bank directory (read-only) or records given in memory. `visa.AuditSource`
// in Python is a thin wrapper of this class.
//
//   StatusOr<std::unique_ptr<PyAuditSource>> s = PyAuditSource::FromJsonl("audits.jsonl");
//   VISA_RETURN_IF_ERROR((*s)->Fetch(keys));   // this batch's keys: one source call at most
//   AuditLookup lookup = (*s)->Lookup();       // valid until the next Fetch
//
// Errors: the sources' (NOT_FOUND for a missing file or bank, INVALID_ARGUMENT naming the
// line of a bad JSONL record). Thread safety: Fetch and Lookup from one thread (the Python
// wrapper holds the GIL); PrefetchAsync from any.
#ifndef VISA_PYTHON_AUDIT_SOURCE_H_
#define VISA_PYTHON_AUDIT_SOURCE_H_

#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "core/records.h"
#include "core/status.h"
#include "trainer/audit_fetcher.h"

namespace visa::python {

class PyAuditSource {
 public:
  static StatusOr<std::unique_ptr<PyAuditSource>> FromJsonl(const std::string& path);
  static StatusOr<std::unique_ptr<PyAuditSource>> FromBank(const std::string& dir);
  static std::unique_ptr<PyAuditSource> FromRecords(std::vector<AuditRecord> records);

  // Makes the records of `keys` the ones Lookup answers (cache first, then the source).
  Status Fetch(const std::vector<std::string>& keys);
  trainer::AuditLookup Lookup() const { return current_.Lookup(); }
  // Loads `keys` into the cache in the background (the next batch's frames).
  void PrefetchAsync(std::vector<std::string> keys) { fetcher_->Prefetch(std::move(keys)); }
  void WaitForPrefetches() { fetcher_->WaitForPrefetches(); }
  trainer::FetcherStats stats() const { return fetcher_->stats(); }
  // Every record, for the dataset confusion prior: the export's or the given records;
  // FAILED_PRECONDITION for a bank (read its export instead).
  StatusOr<std::vector<AuditRecord>> AllRecords();
  const std::string& origin() const { return origin_; }

 private:
  PyAuditSource() = default;
  std::string origin_;
  trainer::JsonlAuditSource* jsonl_ = nullptr;       // owned by fetcher_, when from JSONL
  std::optional<std::vector<AuditRecord>> records_;  // when from records
  std::unique_ptr<trainer::AuditFetcher> fetcher_;
  trainer::FrameAudits current_;
};

}  // namespace visa::python

#endif  // VISA_PYTHON_AUDIT_SOURCE_H_

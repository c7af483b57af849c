// The audits a Python training loop reads, from an export (JSONL of AuditRecord, as `visa
// export` writes it) or from a bank directory (read-only, fetched per frame in one BatchGet and
// cached). The Python fetcher (`visa.AuditSource`) is a thin wrapper of this class.
//
//   StatusOr<std::unique_ptr<AuditSource>> s = AuditSource::FromJsonl("audits.jsonl");
//   VISA_RETURN_IF_ERROR((*s)->Prefetch(keys));   // one round trip for a bank; no-op for JSONL
//   AuditLookup lookup = (*s)->Lookup();          // valid until the next Prefetch
//
// Errors: INVALID_ARGUMENT naming the file and line of a bad JSONL record; the bank's own
// errors (NOT_FOUND for a missing bank). Thread safety: not thread-safe; one per training
// process (the Python wrapper holds the GIL around Prefetch).
#ifndef VISA_PYTHON_AUDIT_SOURCE_H_
#define VISA_PYTHON_AUDIT_SOURCE_H_

#include <memory>
#include <string>
#include <unordered_map>
#include <unordered_set>
#include <vector>

#include "core/records.h"
#include "core/status.h"
#include "storage/bank.h"
#include "trainer/audit_match.h"

namespace visa::python {

class AuditSource {
 public:
  static StatusOr<std::unique_ptr<AuditSource>> FromJsonl(const std::string& path);
  static StatusOr<std::unique_ptr<AuditSource>> FromBank(const std::string& dir);
  // Records given directly (tests, scripts).
  static std::unique_ptr<AuditSource> FromRecords(std::vector<AuditRecord> records);

  // Makes every key in `keys` answerable by Lookup (a bank fetches the keys it has not seen).
  Status Prefetch(const std::vector<std::string>& keys);
  // The record under a key, or nullptr (not found, or not yet prefetched from a bank).
  const AuditRecord* Find(const std::string& key) const;
  trainer::AuditLookup Lookup() const {
    return [this](const std::string& key) { return Find(key); };
  }
  // Records held in memory (the whole export, or what a bank has fetched so far).
  size_t cached() const { return records_.size(); }
  // Every record held, in key order.
  std::vector<const AuditRecord*> Records() const;
  const std::string& origin() const { return origin_; }

 private:
  AuditSource() = default;
  std::string origin_;
  std::unique_ptr<storage::Bank> bank_;  // null for JSONL and in-memory records
  std::unordered_map<std::string, AuditRecord> records_;
  std::unordered_set<std::string> absent_;  // keys a bank does not have
};

}  // namespace visa::python

#endif  // VISA_PYTHON_AUDIT_SOURCE_H_

// Where a trainer's audits come from. An AuditSource answers batch lookups by audit key; the
// AuditFetcher (fetch/audit_fetcher.h) puts an LRU cache and prefetching in front of it.
// Implementations:
//   JsonlAuditSource  a JSONL export (`visa export`; one AuditRecord per line), indexed once
//   BankAuditSource   a bank directory opened read-only (fetch/bank_audit_source.h)
//   GrpcAuditSource   a running audit server's BatchGetAudits (fetch/grpc_audit_source.h)
//
// Thread safety: implementations must allow concurrent BatchGet calls.
#ifndef VISA_FETCH_AUDIT_SOURCE_H_
#define VISA_FETCH_AUDIT_SOURCE_H_

#include <memory>
#include <string>
#include <unordered_map>
#include <vector>

#include "core/records.h"
#include "core/status.h"

namespace visa::fetch {

class AuditSource {
 public:
  virtual ~AuditSource() = default;
  // Appends the records of the keys that have one to *found (any order); keys without an
  // audit are simply absent. Errors (UNAVAILABLE, DATA_LOSS, ...) fail the whole call.
  virtual Status BatchGet(const std::vector<std::string>& keys,
                          std::vector<AuditRecord>* found) = 0;
  // Ends waits inside BatchGet (a retry's backoff) so that the owner can shut down; later
  // retries end at once. From any thread; the default has nothing to end.
  virtual void Cancel() {}
};

// A JSONL export, indexed by key at Open (byte offsets only: records are parsed on demand, so
// memory stays small for a large export). A later line with the same key wins, as in an
// import. Errors at Open: NOT_FOUND (no file), INVALID_ARGUMENT naming the line that is not
// an audit record, or saying what the path is instead (a bank directory, a crop manifest:
// storage/audit_path.h).
class JsonlAuditSource final : public AuditSource {
 public:
  static StatusOr<std::unique_ptr<JsonlAuditSource>> Open(const std::string& path);
  ~JsonlAuditSource() override;

  Status BatchGet(const std::vector<std::string>& keys, std::vector<AuditRecord>* found) override;
  size_t size() const { return index_.size(); }
  // Every record of the file (for building the dataset confusion prior).
  Status ReadAll(std::vector<AuditRecord>* out);

 private:
  struct Span {
    int64_t offset = 0;
    int64_t length = 0;
  };
  JsonlAuditSource(std::string path, int fd) : path_(std::move(path)), fd_(fd) {}
  StatusOr<AuditRecord> ReadAt(const Span& s) const;

  const std::string path_;
  const int fd_;
  std::unordered_map<std::string, Span> index_;  // immutable after Open
};

}  // namespace visa::fetch

#endif  // VISA_FETCH_AUDIT_SOURCE_H_

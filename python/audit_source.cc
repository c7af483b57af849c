#include "python/audit_source.h"

#include <unordered_map>

#include "trainer/bank_audit_source.h"

namespace visa::python {
namespace {

// Records held in memory (tests, scripts); the last record of a key wins.
class MemoryAuditSource final : public trainer::AuditSource {
 public:
  explicit MemoryAuditSource(const std::vector<AuditRecord>& records) {
    for (const AuditRecord& r : records) by_key_.insert_or_assign(r.key(), r);
  }
  Status BatchGet(const std::vector<std::string>& keys, std::vector<AuditRecord>* found) override {
    for (const std::string& k : keys) {
      auto it = by_key_.find(k);
      if (it != by_key_.end()) found->push_back(it->second);
    }
    return Status::Ok();
  }

 private:
  std::unordered_map<std::string, AuditRecord> by_key_;  // immutable after construction
};

}  // namespace

StatusOr<std::unique_ptr<PyAuditSource>> PyAuditSource::FromJsonl(const std::string& path) {
  StatusOr<std::unique_ptr<trainer::JsonlAuditSource>> src = trainer::JsonlAuditSource::Open(path);
  if (!src.ok()) return src.status();
  std::unique_ptr<PyAuditSource> s(new PyAuditSource());
  s->origin_ = path;
  s->jsonl_ = src->get();
  s->fetcher_ = std::make_unique<trainer::AuditFetcher>(*std::move(src));
  return s;
}

StatusOr<std::unique_ptr<PyAuditSource>> PyAuditSource::FromBank(const std::string& dir) {
  StatusOr<std::unique_ptr<trainer::BankAuditSource>> src = trainer::BankAuditSource::Open(dir);
  if (!src.ok()) return src.status();
  std::unique_ptr<PyAuditSource> s(new PyAuditSource());
  s->origin_ = dir;
  s->fetcher_ = std::make_unique<trainer::AuditFetcher>(*std::move(src));
  return s;
}

std::unique_ptr<PyAuditSource> PyAuditSource::FromRecords(std::vector<AuditRecord> records) {
  std::unique_ptr<PyAuditSource> s(new PyAuditSource());
  s->origin_ = "<records>";
  s->fetcher_ =
      std::make_unique<trainer::AuditFetcher>(std::make_unique<MemoryAuditSource>(records));
  s->records_ = std::move(records);
  return s;
}

Status PyAuditSource::Fetch(const std::vector<std::string>& keys) {
  StatusOr<trainer::FrameAudits> a = fetcher_->Fetch(keys);
  if (!a.ok()) return a.status();
  current_ = *std::move(a);
  return Status::Ok();
}

StatusOr<std::vector<AuditRecord>> PyAuditSource::AllRecords() {
  if (records_) return *records_;
  if (jsonl_ != nullptr) {
    std::vector<AuditRecord> all;
    VISA_RETURN_IF_ERROR(jsonl_->ReadAll(&all));
    return all;
  }
  return Status::FailedPrecondition(origin_ +
                                    ": the dataset confusion prior needs every audit; open "
                                    "the bank's JSONL export (visa export) instead");
}

}  // namespace visa::python

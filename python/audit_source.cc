#include "python/audit_source.h"

#include <algorithm>
#include <fstream>

#include "core/record_json.h"

namespace visa::python {

StatusOr<std::unique_ptr<AuditSource>> AuditSource::FromJsonl(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return Status::InvalidArgument(path + ": cannot open");
  std::unique_ptr<AuditSource> s(new AuditSource());
  s->origin_ = path;
  std::string line;
  for (int n = 1; std::getline(in, line); ++n) {
    if (line.find_first_not_of(" \t\r") == std::string::npos) continue;
    StatusOr<AuditRecord> r = AuditRecordFromJsonLine(line);
    if (!r.ok()) {
      return Status::InvalidArgument(path + ":" + std::to_string(n) + ": " + r.status().message());
    }
    std::string key = r->key();
    s->records_.insert_or_assign(std::move(key), *std::move(r));
  }
  return s;
}

StatusOr<std::unique_ptr<AuditSource>> AuditSource::FromBank(const std::string& dir) {
  storage::BankOptions o;
  o.read_only = true;
  StatusOr<std::unique_ptr<storage::Bank>> bank = storage::Bank::Open(dir, o);
  if (!bank.ok()) return bank.status();
  std::unique_ptr<AuditSource> s(new AuditSource());
  s->origin_ = dir;
  s->bank_ = *std::move(bank);
  return s;
}

std::unique_ptr<AuditSource> AuditSource::FromRecords(std::vector<AuditRecord> records) {
  std::unique_ptr<AuditSource> s(new AuditSource());
  s->origin_ = "<records>";
  for (AuditRecord& r : records) {
    std::string key = r.key();
    s->records_.insert_or_assign(std::move(key), std::move(r));
  }
  return s;
}

Status AuditSource::Prefetch(const std::vector<std::string>& keys) {
  if (bank_ == nullptr) return Status::Ok();
  std::vector<std::string> want;
  for (const std::string& k : keys) {
    if (!records_.contains(k) && !absent_.contains(k)) want.push_back(k);
  }
  if (want.empty()) return Status::Ok();
  StatusOr<storage::BatchGetResult> got = bank_->BatchGet(want);
  if (!got.ok()) return got.status();
  for (AuditRecord& r : got->found) {
    std::string key = r.key();
    records_.insert_or_assign(std::move(key), std::move(r));
  }
  for (std::string& k : got->missing) absent_.insert(std::move(k));
  return Status::Ok();
}

const AuditRecord* AuditSource::Find(const std::string& key) const {
  auto it = records_.find(key);
  return it == records_.end() ? nullptr : &it->second;
}

std::vector<const AuditRecord*> AuditSource::Records() const {
  std::vector<const AuditRecord*> out;
  out.reserve(records_.size());
  for (const auto& [key, r] : records_) out.push_back(&r);
  std::sort(out.begin(), out.end(),
            [](const AuditRecord* a, const AuditRecord* b) { return a->key() < b->key(); });
  return out;
}

}  // namespace visa::python

#include "storage/bank_check.h"

#include "storage/bank_manifest.h"
#include "storage/bank_merge.h"

namespace visa::storage {

StatusOr<BankCheckReport> CheckBank(const Bank& bank, const BankCheckOptions& options) {
  BankCheckReport report;
  report.shards = bank.shard_count();
  report.problems = bank.unusable_shards();
  const std::vector<std::string> unusable = report.problems;
  const std::vector<std::string> unverified = bank.unverified_shards();
  // The message of `messages` naming the shard file `path`, or nullptr.
  const auto naming = [](const std::vector<std::string>& messages,
                         const std::string& path) -> const std::string* {
    for (const std::string& m : messages) {
      if (m.find(path) != std::string::npos) return &m;
    }
    return nullptr;
  };
  report.bad_shards = unusable.size();
  if (options.job) options.job->SetTotal(report.shards);
  for (uint32_t i = 0; i < report.shards; ++i) {
    if (StopRequested(options.job)) {
      return Status::Cancelled("interrupted after " + std::to_string(i) + " of " +
                               std::to_string(report.shards) + " shards");
    }
    const std::string path = bank.ShardPath(i);
    if (naming(unusable, path) == nullptr) {
      // A shard read without its identity is not sound, whatever its pages say besides.
      const std::string* identity = naming(unverified, path);
      if (identity != nullptr) report.problems.push_back(*identity);
      Status s = bank.CheckShardIntegrity(i, options.quick);
      if (!s.ok()) report.problems.push_back(s.message());
      if (identity != nullptr || !s.ok()) ++report.bad_shards;
    }
    if (options.job) options.job->Set(i + 1);
  }
  // A manifest that does not parse already refused the open.
  report.manifest = bank.has_manifest();
  report.manifest_path = internal::ManifestPath(bank.dir());
  // A page may be sound while a record on it is not (written by an older version past the
  // limits that the readers enforce): every record is decoded and validated.
  auto note_record = [&](const std::string& what) {
    if (++report.bad_records <= options.max_record_problems) report.problems.push_back(what);
    return Status::Ok();
  };
  Status scan = bank.SalvageAudits(
      [&](const AuditRecord& r) {
        if (StopRequested(options.job)) {
          return Status::Cancelled("interrupted while reading records");
        }
        ++report.records;
        Status v = ValidateAuditRecord(r, "");
        return v.ok() ? v : note_record("audit '" + r.key() + "': " + v.message());
      },
      [&](const UnreadableRecord& u) { return note_record(u.status.message()); },
      [&](const LostRows& l) {
        report.lost += l.audits;
        report.problems.push_back(LostRowsMessage(l));
        return Status::Ok();
      });
  if (scan.code() == StatusCode::kCancelled) return scan;
  if (!scan.ok()) report.problems.push_back("reading the records: " + scan.message());
  return report;
}

}  // namespace visa::storage

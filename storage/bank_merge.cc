#include "storage/bank_merge.h"

#include <filesystem>

namespace visa::storage {
namespace {

StatusOr<std::unique_ptr<Bank>> OpenInput(const std::string& dir, bool salvage) {
  BankOptions o;
  o.read_only = true;
  o.salvage = salvage;
  auto b = Bank::Open(dir, o);
  if (!b.ok()) return b.status().WithContext("merge input " + dir);
  return b;
}

bool SameDir(const std::string& a, const std::string& b) {
  std::error_code ec;
  return std::filesystem::equivalent(a, b, ec);
}

}  // namespace

std::string LostRowsMessage(const LostRows& l) {
  constexpr size_t kKeysShown = 20;
  std::string m = l.shard_path + ": " + (l.exact ? "" : "at most ") + std::to_string(l.audits) +
                  " audits on pages SQLite refuses (" + l.why + ")";
  if (!l.exact) m += ", its indexes too damaged to say more";
  for (size_t i = 0; i < l.keys.size() && i < kKeysShown; ++i) {
    m += (i ? ", '" : ": '") + l.keys[i] + "'";
  }
  if (l.keys.size() > kKeysShown)
    m += " and " + std::to_string(l.keys.size() - kKeysShown) + " more";
  return m;
}

int64_t MergeReport::total_read() const {
  int64_t n = 0;
  for (const auto& s : sources) n += s.read;
  return n;
}

StatusOr<int64_t> CountAuditsIn(const std::vector<std::string>& inputs, bool salvage) {
  int64_t n = 0;
  for (const std::string& dir : inputs) {
    auto b = OpenInput(dir, salvage);
    if (!b.ok()) return b.status();
    StatusOr<int64_t> c = salvage ? (*b)->CountAuditsSalvaging() : (*b)->CountAudits();
    if (!c.ok()) return c.status();
    n += *c;
  }
  return n;
}

StatusOr<MergeReport> MergeBanks(const std::vector<std::string>& inputs, Bank& out,
                                 const MergeOptions& o) {
  if (inputs.empty()) return Status::InvalidArgument("merge: no input banks");
  if (o.batch_size < 1) return Status::InvalidArgument("batch_size: must be >= 1");
  for (const std::string& dir : inputs) {
    if (SameDir(dir, out.dir())) {
      return Status::InvalidArgument("merge input " + dir + " is the output bank");
    }
  }
  MergeReport report;
  int64_t done = 0;
  for (const std::string& dir : inputs) {
    auto in = OpenInput(dir, o.salvage);
    if (!in.ok()) return in.status();
    MergeSourceReport src;
    src.dir = dir;
    src.shards = (*in)->shard_count();
    src.skipped_shards = (*in)->unusable_shards();
    src.unverified_shards = (*in)->unverified_shards();
    StatusOr<std::vector<RunInfo>> runs = (*in)->Runs();
    if (!runs.ok()) return runs.status();
    VISA_RETURN_IF_ERROR(out.PutRuns(*runs));
    src.runs = static_cast<int64_t>(runs->size());
    std::vector<AuditRecord> batch;
    auto flush = [&]() -> Status {
      StatusOr<PutReport> put = out.PutAudits(batch, ConflictPolicy::kPreferValidThenNewer);
      if (!put.ok()) return put.status();
      src.inserted += put->inserted;
      src.replaced += put->replaced;
      src.kept_existing += put->kept_existing;
      done += static_cast<int64_t>(batch.size());
      batch.clear();
      if (o.job) o.job->Set(done);
      if (StopRequested(o.job)) {
        return Status::Cancelled("merge interrupted (rerun to continue; merged audits are kept)");
      }
      return Status::Ok();
    };
    ListFilter every_view;  // each view's audit is copied, not only the chosen ones
    every_view.all_views = true;
    auto with_hint = [&dir](const Status& s) {
      return Status(s.code(), "merge input " + dir + ": " + s.message() +
                                  " (visa merge --salvage leaves it out)");
    };
    auto unreadable = [&](const UnreadableRecord& u) -> Status {
      if (!o.salvage) return with_hint(u.status);
      src.left_out_records.push_back(u.status.message());
      return Status::Ok();
    };
    auto take = [&](const AuditRecord& r) -> Status {
      ++src.read;
      if (Status v = ValidateImportedRecord(r, ""); !v.ok()) {
        v = Status(v.code(), "audit '" + r.key() + "': " + v.message());
        if (!o.salvage) return with_hint(v);
        src.left_out_records.push_back(v.message());
        return Status::Ok();
      }
      batch.push_back(r);
      return static_cast<int>(batch.size()) >= o.batch_size ? flush() : Status::Ok();
    };
    auto lost = [&src](const LostRows& l) {
      src.lost_audits += l.audits;
      src.lost_rows.push_back(LostRowsMessage(l));
      return Status::Ok();
    };
    Status s = o.salvage ? (*in)->SalvageAudits(take, unreadable, lost)
                         : (*in)->ForEachAudit(every_view, take, unreadable);
    if (s.ok() && !batch.empty()) s = flush();
    if (!s.ok()) return s;
    report.sources.push_back(std::move(src));
  }
  return report;
}

}  // namespace visa::storage

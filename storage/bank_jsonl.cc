#include "storage/bank_jsonl.h"

#include "core/record_json.h"

namespace visa::storage {

StatusOr<int64_t> ExportJsonl(const Bank& bank, std::ostream& out, const ExportOptions& o) {
  int64_t n = 0;
  Status s = bank.ForEachAudit(o.filter, [&](const AuditRecord& r) -> Status {
    if (StopRequested(o.job)) return Status::Cancelled("export interrupted");
    out << AuditRecordToJsonLine(r) << '\n';
    if (!out) return Status::Internal("cannot write the export (disk full?)");
    if (++n % 500 == 0 && o.job) o.job->Set(n);
    return Status::Ok();
  });
  if (!s.ok()) return s;
  out.flush();
  if (!out) return Status::Internal("cannot write the export (disk full?)");
  if (o.job) o.job->Set(n);
  return n;
}

StatusOr<ImportReport> ImportJsonl(Bank& bank, std::istream& in, const ImportOptions& o) {
  if (o.batch_size < 1) return Status::InvalidArgument("batch_size: must be >= 1");
  ImportReport report;
  std::vector<AuditRecord> batch;
  auto flush = [&]() -> Status {
    if (batch.empty()) return Status::Ok();
    StatusOr<PutReport> put =
        bank.PutAudits(batch, o.replace_images ? ConflictPolicy::kPreferValidThenNewer
                                               : ConflictPolicy::kPreferValidThenNewerSameImage);
    if (!put.ok()) return put.status().WithContext(o.source);
    report.put.inserted += put->inserted;
    report.put.replaced += put->replaced;
    report.put.kept_existing += put->kept_existing;
    batch.clear();
    if (o.job) o.job->Set(report.lines);
    return Status::Ok();
  };
  std::string line;
  int64_t line_no = 0;
  while (std::getline(in, line)) {
    ++line_no;
    if (line.find_first_not_of(" \t\r") == std::string::npos) continue;
    StatusOr<AuditRecord> r = AuditRecordFromJsonLine(line);
    if (r.ok()) {
      // What the bank would refuse in its batch, refused here with its line named.
      if (Status v = ValidateImportedRecord(*r, ""); !v.ok()) r = v;
    }
    if (!r.ok()) {
      VISA_RETURN_IF_ERROR(flush());
      return r.status().WithContext(o.source + ":" + std::to_string(line_no));
    }
    ++report.lines;
    batch.push_back(std::move(r).value());
    if (static_cast<int>(batch.size()) >= o.batch_size) {
      VISA_RETURN_IF_ERROR(flush());
      if (StopRequested(o.job)) {
        return Status::Cancelled("import interrupted after line " + std::to_string(line_no) +
                                 " (rerun to continue; imported lines are kept)");
      }
    }
  }
  if (in.bad()) return Status::Internal("cannot read " + o.source);
  VISA_RETURN_IF_ERROR(flush());
  return report;
}

}  // namespace visa::storage

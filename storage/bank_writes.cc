// Bank's audit writes: PutAudits and CommitAudits (bank.h), a shard per thread for big batches
// (shard_writers.h).
#include <algorithm>

#include "core/record_limits.h"
#include "core/view_key.h"
#include "storage/bank.h"
#include "storage/bank_impl.h"
#include "storage/row_codec.h"
#include "storage/shard_writers.h"

namespace visa::storage {

namespace {

int StatusRank(AuditStatus s) {
  switch (s) {
    case AuditStatus::kValid:
    case AuditStatus::kRepaired:
      return 2;
    case AuditStatus::kInvalid:
      return 1;
    case AuditStatus::kFailed:
      return 0;
  }
  return 0;
}

const std::string& UpsertAuditSql() {
  using namespace internal;
  static const std::string k =
      "INSERT INTO items(audit_key, state, attempts, lease_expiry_ms, error, created_ms, " +
      CropColumns() + ", " + AuditColumns() + ") VALUES(?1, 2, ?2, NULL, ?3, ?4, " +
      Placeholders(5, kCropParams) + ", " + Placeholders(5 + kCropParams, kAuditParams) +
      ") ON CONFLICT(audit_key) DO UPDATE SET state = 2, attempts = excluded.attempts, "
      "lease_expiry_ms = NULL, error = excluded.error, created_ms = CASE WHEN "
      "excluded.created_ms = 0 THEN items.created_ms ELSE excluded.created_ms END, " +
      ExcludedAssignments(CropColumns()) + ", " + ExcludedAssignments(AuditColumns());
  return k;
}

}  // namespace

// ---- audits

Status ValidateAuditRecord(const AuditRecord& r, const std::string& where) {
  return internal::ValidateForStorage(r, where);
}

Status ValidateImportedRecord(const AuditRecord& r, const std::string& where) {
  VISA_RETURN_IF_ERROR(ValidateAuditRecord(r, where));
  const std::string crop = where.empty() ? "crop." : where + ".crop.";
  VISA_RETURN_IF_ERROR(ValidateAuditKey(r.crop.audit_key, crop + "audit_key"));
  if (!r.crop.instance_key.empty()) {
    VISA_RETURN_IF_ERROR(ValidateAuditKey(r.crop.instance_key, crop + "instance_key"));
  }
  return Status::Ok();
}

Status Bank::CommitAudits(const std::vector<AuditRecord>& audits) {
  StatusOr<PutReport> r = PutAudits(audits, ConflictPolicy::kReplace);
  return r.status();
}

StatusOr<PutReport> Bank::CommitLeased(const std::vector<AuditRecord>& audits) {
  return PutAudits(audits, ConflictPolicy::kOnlyWhileLeased);
}

namespace {

// Writes audits[i] for every i of `rows` (all of one shard) in one transaction.
StatusOr<PutReport> PutIntoShard(ShardHandle& shard, const std::vector<AuditRecord>& audits,
                                 const std::vector<size_t>& rows, ConflictPolicy conflicts,
                                 const ReauditPolicy& policy, bool keep_images) {
  ShardWriter sw(shard);
  Connection& w = sw.conn();
  WriteTxn txn(w);
  VISA_RETURN_IF_ERROR(txn.status());
  PutReport part;
  std::string crop_blob, audit_blob;  // packed columns, reused row after row
  for (size_t i : rows) {
    const AuditRecord& r = audits[i];
    if (conflicts == ConflictPolicy::kPreferValidThenNewer ||
        conflicts == ConflictPolicy::kPreferValidThenNewerSameImage) {
      Stmt q = w.Prepare("SELECT status, completed_ms, image_hash FROM items WHERE audit_key = ?1");
      q.BindText(1, r.key());
      StepResult st = q.Step();
      if (st == StepResult::kError) return q.error("look up " + r.key());
      if (st == StepResult::kRow && conflicts == ConflictPolicy::kPreferValidThenNewerSameImage &&
          !q.IsNull(2) && !q.Text(2).empty() && q.Text(2) != r.crop.image_hash) {
        return Status::AlreadyExists("key '" + r.key() + "' is stored with image " + q.Text(2) +
                                     ", the record's crop has image " + r.crop.image_hash +
                                     ": importing it would replace the stored crop (import with "
                                     "--replace-images to take the record's)");
      }
      if (st == StepResult::kRow && !q.IsNull(0)) {
        int old_rank = StatusRank(static_cast<AuditStatus>(std::clamp<int64_t>(q.Int(0), 0, 3)));
        int new_rank = StatusRank(r.status);
        bool wins = new_rank > old_rank || (new_rank == old_rank && r.completed_unix_ms > q.Int(1));
        if (!wins) {
          ++part.kept_existing;
          continue;
        }
        ++part.replaced;
      } else {
        ++part.inserted;
      }
    } else if (conflicts == ConflictPolicy::kOnlyWhileLeased) {
      // The fence: the answer is for the image the key was leased with, and the key is still
      // leased with it. A replace meanwhile re-queued the key with another image: keep that.
      Stmt q = w.Prepare("SELECT state = 1 AND image_hash = ?2 FROM items WHERE audit_key = ?1");
      q.BindText(1, r.key());
      q.BindText(2, r.crop.image_hash);
      StepResult st = q.Step();
      if (st == StepResult::kError) return q.error("look up " + r.key());
      if (st != StepResult::kRow || q.Int(0) == 0) {
        part.stale.push_back(r.key());
        continue;
      }
      ++part.inserted;
    } else {
      ++part.inserted;  // kReplace does not look first: `inserted` counts every record
    }
    {
      // No RETURNING: SQLite runs it through a temporary table per execution, which cost
      // more than the row itself. The image goes by key instead (the index page is hot).
      Stmt up = w.Prepare(UpsertAuditSql());
      up.BindTextRef(1, r.key());
      up.BindInt(2, r.attempts);
      BindOptError(up, 3, r.error);
      up.BindInt(4, r.created_unix_ms);
      internal::BindCrop(up, 5, r.crop, &crop_blob);
      internal::BindAudit(up, 5 + internal::kCropParams, r, &audit_blob);
      VISA_RETURN_IF_ERROR(up.Run("store audit " + r.key()));
    }
    // The instance's chosen audit, and the next view when the policy re-audits this one.
    VISA_RETURN_IF_ERROR(SettleInstance(w, InstanceKeyOf(r.crop), policy, /*reconcile=*/false));
    if (!keep_images) {
      Stmt del = w.Prepare(
          "DELETE FROM images WHERE item_id = (SELECT id FROM items WHERE audit_key = ?1)");
      del.BindTextRef(1, r.key());
      VISA_RETURN_IF_ERROR(del.Run("drop image of " + r.key()));
    }
  }
  VISA_RETURN_IF_ERROR(txn.Commit());
  return part;
}

}  // namespace

StatusOr<PutReport> Bank::PutAudits(const std::vector<AuditRecord>& audits, ConflictPolicy policy) {
  VISA_RETURN_IF_ERROR(impl_->CheckWritable());
  std::vector<std::vector<size_t>> by_shard(impl_->n);
  for (size_t i = 0; i < audits.size(); ++i) {
    if (Status v = internal::ValidateForStorage(audits[i], ""); !v.ok()) {
      // Again with the record's place named (built only for the record at fault).
      return internal::ValidateForStorage(audits[i], "audits[" + std::to_string(i) + "]");
    }
    by_shard[impl_->ShardIndexOf(audits[i].key())].push_back(i);
  }
  const ReauditPolicy reaudit = impl_->Policy();
  const std::vector<StatusOr<PutReport>> parts = internal::WriteShards<StatusOr<PutReport>>(
      by_shard,
      [&](uint32_t sh) {
        return PutIntoShard(*impl_->shards[sh], audits, by_shard[sh], policy, reaudit,
                            impl_->opts.keep_images);
      },
      [](const StatusOr<PutReport>& p) { return p.ok(); }, PutReport{});
  PutReport report;
  for (const StatusOr<PutReport>& part : parts) {
    if (!part.ok()) return part.status();
    report.inserted += part->inserted;
    report.replaced += part->replaced;
    report.kept_existing += part->kept_existing;
    report.stale.insert(report.stale.end(), part->stale.begin(), part->stale.end());
  }
  return report;
}

}  // namespace visa::storage

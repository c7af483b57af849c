// Bank's queue: enqueue, lease, release, fail, retry, expire (bank.h).
#include <algorithm>
#include <optional>

#include "core/image_header.h"
#include "core/record_json.h"
#include "core/shard.h"
#include "core/view_key.h"
#include "storage/bank.h"
#include "storage/bank_impl.h"
#include "storage/row_codec.h"

namespace visa::storage {

namespace {

// The parameter of the new row's state: pending, or held for a view k >= 1.
const std::string& StateParam() {
  static const std::string k = "?" + std::to_string(3 + internal::kCropParams);
  return k;
}

CropState InitialState(const CropRecord& c) {
  return c.view_rank >= 1 ? CropState::kHeld : CropState::kPending;
}

const std::string& InsertCropSql() {
  using namespace internal;
  static const std::string k = "INSERT INTO items(audit_key, state, attempts, created_ms, " +
                               CropColumns() + ") VALUES(?1, " + StateParam() + ", 0, ?2, " +
                               Placeholders(3, kCropParams) + ")";
  return k;
}

const std::string& ReplaceCropSql() {
  using namespace internal;
  static const std::string k =
      "UPDATE items SET state = " + StateParam() +
      ", attempts = 0, lease_expiry_ms = NULL, error = NULL, chosen_of = NULL, created_ms = ?2, " +
      ParamAssignments(CropColumns(), 3) + ", " + NullAssignments(AuditColumns()) +
      " WHERE id = ?1";
  return k;
}
}  // namespace

// ---- the queue

StatusOr<std::vector<EnqueueResult>> Bank::Enqueue(const std::vector<CropToEnqueue>& crops,
                                                   bool replace) {
  VISA_RETURN_IF_ERROR(impl_->CheckWritable());
  std::vector<EnqueueResult> results(crops.size());
  std::vector<std::string> hashes(crops.size());
  std::vector<std::vector<size_t>> by_shard(impl_->n);
  for (size_t i = 0; i < crops.size(); ++i) {
    const std::string where = "crops[" + std::to_string(i) + "]";
    const CropToEnqueue& c = crops[i];
    Status s = internal::ValidateCrop(c.crop, where);
    if (s.ok() && c.jpeg.empty()) s = Status::InvalidArgument(where + ".jpeg: empty");
    if (s.ok() && ImageFormatOf(c.jpeg) == ImageFormat::kUnknown) {
      s = Status::InvalidArgument(where + ".jpeg: neither a JPEG nor a PNG (by its first bytes)");
    }
    if (s.ok()) {
      hashes[i] = Hex64(Fnv1a64(c.jpeg));
      if (!c.crop.image_hash.empty() && c.crop.image_hash != hashes[i]) {
        s = Status::InvalidArgument(where + ".crop.image_hash: '" + c.crop.image_hash +
                                    "' does not match the image bytes (their hash is " + hashes[i] +
                                    ")");
      }
    }
    if (!s.ok()) {
      results[i] = {EnqueueOutcome::kRejected, s};
      continue;
    }
    by_shard[impl_->ShardIndexOf(c.crop.audit_key)].push_back(i);
  }
  const int64_t now = impl_->Now();
  const ReauditPolicy policy = impl_->Policy();
  for (uint32_t sh = 0; sh < impl_->n; ++sh) {
    if (by_shard[sh].empty()) continue;
    ShardHandle& shard = *impl_->shards[sh];
    ShardWriter sw(shard);
    Connection& w = sw.conn();
    WriteTxn txn(w);
    VISA_RETURN_IF_ERROR(txn.status());
    std::string packed;
    for (size_t i : by_shard[sh]) {
      CropRecord crop = crops[i].crop;
      crop.image_hash = hashes[i];
      std::optional<int64_t> id;
      std::string old_hash;
      {
        Stmt q = w.Prepare("SELECT id, image_hash FROM items WHERE audit_key = ?1");
        q.BindText(1, crop.audit_key);
        StepResult r = q.Step();
        if (r == StepResult::kError) return q.error("look up " + crop.audit_key);
        if (r == StepResult::kRow) {
          id = q.Int(0);
          old_hash = q.Text(1);
        }
      }
      if (id && old_hash == crop.image_hash) {
        results[i] = {EnqueueOutcome::kAlreadyKnown, Status::Ok()};
        continue;
      }
      if (id && !replace) {
        results[i] = {EnqueueOutcome::kRejected,
                      Status::AlreadyExists(
                          "crops[" + std::to_string(i) + "]: key '" + crop.audit_key +
                          "' is already in the bank with image " + old_hash + ", not " +
                          crop.image_hash + " (enqueue with replace to audit the new image)")};
        continue;
      }
      const bool existed = id.has_value();
      if (existed) {
        Stmt u = w.Prepare(ReplaceCropSql());
        u.BindInt(1, *id);
        u.BindInt(2, now);
        internal::BindCrop(u, 3, crop, &packed);
        u.BindInt(3 + internal::kCropParams, static_cast<int>(InitialState(crop)));
        VISA_RETURN_IF_ERROR(u.Run("replace " + crop.audit_key));
      } else {
        Stmt ins = w.Prepare(InsertCropSql());
        ins.BindText(1, crop.audit_key);
        ins.BindInt(2, now);
        internal::BindCrop(ins, 3, crop, &packed);
        ins.BindInt(3 + internal::kCropParams, static_cast<int>(InitialState(crop)));
        VISA_RETURN_IF_ERROR(ins.Run("enqueue " + crop.audit_key));
        id = w.LastInsertRowid();
      }
      if (crops[i].store_image) {
        Stmt img = w.Prepare("INSERT OR REPLACE INTO images(item_id, jpeg) VALUES(?1, ?2)");
        img.BindInt(1, *id);
        img.BindBlobRef(2, crops[i].jpeg);
        VISA_RETURN_IF_ERROR(img.Run("store image of " + crop.audit_key));
      } else if (existed) {  // file-backed now: the replaced crop's bytes go
        Stmt del = w.Prepare("DELETE FROM images WHERE item_id = ?1");
        del.BindInt(1, *id);
        VISA_RETURN_IF_ERROR(del.Run("drop image of " + crop.audit_key));
      }
      // A replaced audit may have been the instance's chosen one; a new view may be due now.
      if (existed || crop.view_rank >= 1) {
        VISA_RETURN_IF_ERROR(SettleInstance(w, InstanceKeyOf(crop), policy, /*reconcile=*/false));
      }
      results[i] = {existed ? EnqueueOutcome::kReplaced : EnqueueOutcome::kAccepted, Status::Ok()};
    }
    VISA_RETURN_IF_ERROR(txn.Commit());
  }
  return results;
}

namespace {

StatusOr<std::vector<LeasedCrop>> LeaseFromShard(ShardHandle& shard, int k, int64_t expiry) {
  std::vector<LeasedCrop> out;
  ShardWriter sw(shard);
  Connection& w = sw.conn();
  WriteTxn txn(w);
  VISA_RETURN_IF_ERROR(txn.status());
  std::vector<int64_t> ids;
  {
    Stmt q = w.Prepare("SELECT id FROM items WHERE state = 0 ORDER BY priority DESC, id LIMIT ?1");
    q.BindInt(1, k);
    StepResult r;
    while ((r = q.Step()) == StepResult::kRow) ids.push_back(q.Int(0));
    if (r == StepResult::kError) return q.error("find pending crops");
  }
  if (ids.empty()) return out;
  static const std::string kRead = "SELECT audit_key, attempts, created_ms, " +
                                   internal::CropColumns() +
                                   ", (SELECT jpeg FROM images WHERE item_id = items.id) "
                                   "FROM items WHERE id = ?1";
  for (int64_t id : ids) {
    Stmt u = w.Prepare(
        "UPDATE items SET state = 1, attempts = attempts + 1, lease_expiry_ms = ?2 WHERE id = ?1");
    u.BindInt(1, id);
    u.BindInt(2, expiry);
    VISA_RETURN_IF_ERROR(u.Run("lease"));
    Stmt q = w.Prepare(kRead);
    q.BindInt(1, id);
    if (q.Step() != StepResult::kRow) return q.error("read leased crop");
    LeasedCrop lc;
    std::string key = q.Text(0);
    lc.attempts = static_cast<int>(q.Int(1));
    lc.created_unix_ms = q.Int(2);
    StatusOr<CropRecord> crop = internal::ReadCrop(q, 3, key);
    if (!crop.ok()) return crop.status();
    lc.crop = std::move(crop).value();
    lc.jpeg = q.Blob(3 + internal::kCropParams);
    lc.lease_expiry_unix_ms = expiry;
    out.push_back(std::move(lc));
  }
  VISA_RETURN_IF_ERROR(txn.Commit());
  return out;
}

}  // namespace

StatusOr<std::vector<LeasedCrop>> Bank::LeasePending(int max_n, std::chrono::milliseconds lease) {
  VISA_RETURN_IF_ERROR(impl_->CheckWritable());
  if (max_n < 1 || max_n > 100000) return Status::InvalidArgument("max_n: must be in [1, 100000]");
  if (lease.count() <= 0) return Status::InvalidArgument("lease: must be positive");
  const int64_t expiry = impl_->Now() + lease.count();
  const uint32_t n = impl_->n;
  const uint32_t first = impl_->lease_turn.fetch_add(1) % n;
  std::vector<LeasedCrop> out;
  std::vector<bool> drained(n, false);
  // First pass: an equal share from every shard, starting at a rotating shard; then whatever
  // is still wanted from shards that had more.
  const int share = static_cast<int>((max_n + n - 1) / n);
  for (int pass = 0; pass < 2 && static_cast<int>(out.size()) < max_n; ++pass) {
    for (uint32_t j = 0; j < n && static_cast<int>(out.size()) < max_n; ++j) {
      uint32_t i = (first + j) % n;
      if (drained[i]) continue;
      int want = max_n - static_cast<int>(out.size());
      if (pass == 0) want = std::min(want, share);
      auto got = LeaseFromShard(*impl_->shards[i], want, expiry);
      if (!got.ok()) return got.status();
      if (static_cast<int>(got->size()) < want) drained[i] = true;
      for (LeasedCrop& c : *got) out.push_back(std::move(c));
    }
  }
  return out;
}

namespace {

// Why an UPDATE guarded by state (and, when image_hash is not empty, by the image) matched
// nothing: NOT_FOUND or FAILED_PRECONDITION.
Status ExplainNoChange(Connection& w, std::string_view key, std::string_view wanted,
                       std::string_view image_hash = {}) {
  Stmt q = w.Prepare("SELECT state, image_hash FROM items WHERE audit_key = ?1");
  q.BindText(1, key);
  StepResult r = q.Step();
  if (r == StepResult::kError) return q.error("look up");
  if (r == StepResult::kDone)
    return Status::NotFound("no crop with key '" + std::string(key) + "'");
  if (!image_hash.empty() && q.Text(1) != image_hash) {
    return Status::FailedPrecondition("crop '" + std::string(key) + "' now holds image " +
                                      q.Text(1) + ", not " + std::string(image_hash) +
                                      " (it was replaced meanwhile)");
  }
  int64_t st = q.Int(0);
  std::string name = st >= 0 && st <= 4 ? std::string(CropStateName(static_cast<CropState>(st)))
                                        : std::to_string(st);
  return Status::FailedPrecondition("crop '" + std::string(key) + "' is " + name + ", not " +
                                    std::string(wanted));
}

}  // namespace

namespace {

// Runs a constant UPDATE of one key's state (?1 key, ?2 error, ?3 the image hash fencing it or
// "") in its own transaction; `wanted` names the states it applies to, for the error when none
// matched.
Status UpdateItemState(Bank::Impl& impl, std::string_view key, std::string_view error,
                       std::string_view image_hash, const char* sql, std::string_view wanted) {
  VISA_RETURN_IF_ERROR(impl.CheckWritable());
  if (key.empty()) return Status::InvalidArgument("key: empty");
  ShardHandle& shard = impl.ShardOfKey(key);
  ShardWriter sw(shard);
  Connection& w = sw.conn();
  WriteTxn txn(w);
  VISA_RETURN_IF_ERROR(txn.status());
  Stmt u = w.Prepare(sql);
  u.BindText(1, key);
  BindOptError(u, 2, error);
  u.BindText(3, image_hash);
  VISA_RETURN_IF_ERROR(u.Run("update crop state"));
  if (w.Changes() == 0) return ExplainNoChange(w, key, wanted, image_hash);
  return txn.Commit();
}

}  // namespace

Status Bank::ReleaseLease(std::string_view key, std::string_view error, bool refund_attempt,
                          std::string_view image_hash) {
  return UpdateItemState(
      *impl_, key, error, image_hash,
      refund_attempt ? "UPDATE items SET state = 0, lease_expiry_ms = NULL, error = ?2, "
                       "attempts = max(attempts - 1, 0) WHERE audit_key = ?1 AND state = 1 "
                       "AND (?3 = '' OR image_hash = ?3)"
                     : "UPDATE items SET state = 0, lease_expiry_ms = NULL, error = ?2 "
                       "WHERE audit_key = ?1 AND state = 1 AND (?3 = '' OR image_hash = ?3)",
      "leased");
}

Status Bank::MarkFailed(std::string_view key, std::string_view error) {
  AuditRecord failure;
  failure.crop.audit_key = std::string(key);
  failure.crop.view_rank = ViewRankOfKey(key);  // a view's key names its rank and instance
  if (failure.crop.view_rank >= 1) failure.crop.instance_key = std::string(InstanceKeyOfKey(key));
  failure.status = AuditStatus::kFailed;
  failure.error = std::string(error);
  return MarkFailed(failure);
}

Status Bank::MarkFailed(const AuditRecord& failure) {
  VISA_RETURN_IF_ERROR(impl_->CheckWritable());
  VISA_RETURN_IF_ERROR(internal::ValidateForStorage(failure, "failure"));
  if (failure.status != AuditStatus::kFailed) {
    return Status::InvalidArgument("failure.status: must be failed, not " +
                                   std::string(AuditStatusName(failure.status)));
  }
  AuditRecord r = failure;
  if (r.completed_unix_ms == 0) r.completed_unix_ms = impl_->Now();
  // The failure is the crop's audit record (status failed, reason in `error`); the crop, its
  // attempts (leases) and its JPEG stay, so that RetryFailed can queue it again.
  static const std::string kFence = "?" + std::to_string(3 + internal::kAuditParams);
  static const std::string kSql =
      "UPDATE items SET state = 3, lease_expiry_ms = NULL, error = ?2, " +
      internal::ParamAssignments(internal::AuditColumns(), 3) +
      " WHERE audit_key = ?1 AND state IN (0, 1, 3) AND (" + kFence +
      " = '' OR image_hash = " + kFence + ")";
  ShardHandle& shard = impl_->ShardOfKey(r.key());
  ShardWriter sw(shard);
  Connection& w = sw.conn();
  WriteTxn txn(w);
  VISA_RETURN_IF_ERROR(txn.status());
  Stmt u = w.Prepare(kSql);
  std::string packed;  // bound without a copy: lives until the statement has run
  u.BindText(1, r.key());
  BindOptError(u, 2, r.error);
  internal::BindAudit(u, 3, r, &packed);
  u.BindText(3 + internal::kAuditParams, r.crop.image_hash);
  VISA_RETURN_IF_ERROR(u.Run("mark " + r.key() + " failed"));
  if (w.Changes() == 0) return ExplainNoChange(w, r.key(), "pending or leased", r.crop.image_hash);
  // The failure may be the instance's audit for now, and makes its next view due.
  VISA_RETURN_IF_ERROR(SettleInstance(w, InstanceKeyOfKey(r.key()), impl_->Policy(),
                                      /*reconcile=*/false));
  return txn.Commit();
}

namespace {

// Runs one constant UPDATE in every shard (with ?1 bound to `arg`), summing changed rows.
StatusOr<int64_t> UpdateEveryShard(const std::vector<std::unique_ptr<ShardHandle>>& shards,
                                   const char* sql, int64_t arg) {
  int64_t total = 0;
  for (const auto& sp : shards) {
    ShardWriter sw(*sp);
    Connection& w = sw.conn();
    WriteTxn txn(w);
    VISA_RETURN_IF_ERROR(txn.status());
    Stmt u = w.Prepare(sql);
    u.BindInt(1, arg);
    VISA_RETURN_IF_ERROR(u.Run(sql));
    total += w.Changes();
    VISA_RETURN_IF_ERROR(txn.Commit());
  }
  return total;
}

}  // namespace

StatusOr<int64_t> Bank::RetryFailed() {
  VISA_RETURN_IF_ERROR(impl_->CheckWritable());
  // The failure records go with the failed state: a pending crop has no audit (so is no
  // instance's chosen one: each instance's choice is made again).
  // A view k >= 1 goes back to held: the policy releases it again when it is due.
  static const std::string kSql =
      "UPDATE items SET state = CASE WHEN view_rank >= 1 THEN 4 ELSE 0 END, attempts = 0, "
      "chosen_of = NULL, " +
      internal::NullAssignments(internal::AuditColumns()) + " WHERE state = 3";
  const ReauditPolicy policy = impl_->Policy();
  int64_t total = 0;
  for (const auto& sp : impl_->shards) {
    ShardWriter sw(*sp);
    Connection& w = sw.conn();
    WriteTxn txn(w);
    VISA_RETURN_IF_ERROR(txn.status());
    Stmt q =
        w.Prepare("SELECT DISTINCT coalesce(instance_key, audit_key) FROM items WHERE state = 3");
    StatusOr<std::vector<std::string>> instances = q.ColumnTexts("find failed crops");
    if (!instances.ok()) return instances.status();
    Stmt u = w.Prepare(kSql);
    VISA_RETURN_IF_ERROR(u.Run("retry failed crops"));
    total += w.Changes();
    for (const std::string& key : *instances) {
      VISA_RETURN_IF_ERROR(SettleInstance(w, key, policy, /*reconcile=*/false));
    }
    VISA_RETURN_IF_ERROR(txn.Commit());
  }
  return total;
}

StatusOr<int64_t> Bank::ExpireLeases() {
  VISA_RETURN_IF_ERROR(impl_->CheckWritable());
  return UpdateEveryShard(impl_->shards,
                          "UPDATE items SET state = 0, lease_expiry_ms = NULL WHERE state = 1 AND "
                          "(lease_expiry_ms IS NULL OR lease_expiry_ms <= ?1)",
                          impl_->Now());
}

StatusOr<int64_t> Bank::ExpireLeases(const std::function<bool(std::string_view key)>& keep) {
  VISA_RETURN_IF_ERROR(impl_->CheckWritable());
  const int64_t now = impl_->Now();
  int64_t total = 0;
  for (const auto& sp : impl_->shards) {
    ShardWriter sw(*sp);
    Connection& w = sw.conn();
    WriteTxn txn(w);
    VISA_RETURN_IF_ERROR(txn.status());
    Stmt q = w.Prepare(
        "SELECT audit_key FROM items WHERE state = 1 AND (lease_expiry_ms IS NULL OR "
        "lease_expiry_ms <= ?1)");
    q.BindInt(1, now);
    StatusOr<std::vector<std::string>> expired = q.ColumnTexts("find expired leases");
    if (!expired.ok()) return expired.status();
    for (const std::string& key : *expired) {
      if (keep && keep(key)) continue;
      Stmt u = w.Prepare(
          "UPDATE items SET state = 0, lease_expiry_ms = NULL WHERE audit_key = ?1 AND state = 1");
      u.BindText(1, key);
      VISA_RETURN_IF_ERROR(u.Run("expire lease"));
      total += w.Changes();
    }
    VISA_RETURN_IF_ERROR(txn.Commit());
  }
  return total;
}

StatusOr<int64_t> Bank::ReleaseAllLeases() {
  VISA_RETURN_IF_ERROR(impl_->CheckWritable());
  return UpdateEveryShard(impl_->shards,
                          "UPDATE items SET state = 0, lease_expiry_ms = NULL WHERE state = 1 AND "
                          "?1 = 0",
                          0);
}

}  // namespace visa::storage

#include "storage/bank.h"

#include <algorithm>
#include <atomic>
#include <filesystem>
#include <map>
#include <random>
#include <thread>

#include "core/image_header.h"
#include "core/record_json.h"
#include "core/shard.h"
#include "storage/bank_impl.h"
#include "storage/row_codec.h"
#include "storage/schema.h"
#include "storage/shard_files.h"
#include "storage/shard_writers.h"

namespace visa::storage {

using internal::Connection;
using internal::OpenMode;
using internal::StepResult;
using internal::Stmt;
using internal::WriteTxn;

namespace {

constexpr size_t kMaxIdleReaders = 8;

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

const std::string& InsertCropSql() {
  using namespace internal;
  static const std::string k = "INSERT INTO items(audit_key, state, attempts, created_ms, " +
                               CropColumns() + ") VALUES(?1, 0, 0, ?2, " +
                               Placeholders(3, kCropParams) + ")";
  return k;
}

const std::string& ReplaceCropSql() {
  using namespace internal;
  static const std::string k =
      "UPDATE items SET state = 0, attempts = 0, lease_expiry_ms = NULL, error = NULL, "
      "created_ms = ?2, " +
      ParamAssignments(CropColumns(), 3) + ", " + NullAssignments(AuditColumns()) +
      " WHERE id = ?1";
  return k;
}

void BindOptError(Stmt& s, int i, std::string_view error) {
  if (error.empty())
    s.BindNull(i);
  else
    s.BindText(i, error);
}

std::string NewRunId(int64_t now_ms) {
  std::random_device rd;
  uint64_t r = (uint64_t{rd()} << 32) ^ rd();
  return "run-" + std::to_string(now_ms) + "-" + Hex64(r).substr(0, 8);
}

}  // namespace

StatusOr<std::unique_ptr<Connection>> OpenReader(const std::string& path, int busy_timeout_ms) {
  auto c = Connection::Open(path, OpenMode::kReadOnly, busy_timeout_ms);
  if (!c.ok()) return c.status();
  VISA_RETURN_IF_ERROR((*c)->Exec(internal::kReaderPragmas));
  return c;
}

std::string_view CropStateName(CropState s) {
  static constexpr std::string_view k[] = {"pending", "leased", "done", "failed"};
  return k[static_cast<int>(s)];
}

std::string_view EnqueueOutcomeName(EnqueueOutcome o) {
  static constexpr std::string_view k[] = {"accepted", "already_known", "replaced", "rejected"};
  return k[static_cast<int>(o)];
}

bool BankExists(const std::string& dir) {
  auto files = internal::ListShardFiles(dir);
  return files.ok() && !files->empty();
}

// ---- Impl

Bank::Impl::ReadConn::~ReadConn() {
  if (r_.conn == nullptr) return;
  std::lock_guard lk(shard_->read_mu);
  if (shard_->idle_readers.size() < kMaxIdleReaders) {
    shard_->idle_readers.push_back(std::move(r_));
  }
}

Bank::Impl::~Impl() {
  {
    std::lock_guard lk(reaper_mu_);
    stopping_ = true;
  }
  reaper_cv_.notify_all();
  if (reaper_.joinable()) reaper_.join();
}

void Bank::Impl::StartReaper() {
  reaper_ = std::thread([this] { ReapLoop(); });
}

void Bank::Impl::WatchForeignCommits(ShardHandle& s) {
  if (!s.unusable.ok()) return;
  if (s.watcher == nullptr) {
    auto c = OpenReader(s.path, opts.busy_timeout_ms);
    if (!c.ok()) return;  // tried again next period; reads report their own errors
    s.watcher = std::move(c).value();
  }
  StatusOr<int64_t> v = s.watcher->QueryInt("PRAGMA data_version");
  if (!v.ok()) return;
  if (s.data_version >= 0 && *v != s.data_version) s.generation.fetch_add(1);
  s.data_version = *v;
}

void Bank::Impl::ReapLoop() {
  std::unique_lock lk(reaper_mu_);
  for (const auto& sp : shards) WatchForeignCommits(*sp);  // the baseline
  while (!reaper_cv_.wait_for(lk, kSnapshotMaxAge, [this] { return stopping_; })) {
    const auto now = std::chrono::steady_clock::now();
    for (const auto& sp : shards) WatchForeignCommits(*sp);
    for (const auto& sp : shards) {
      std::lock_guard rl(sp->read_mu);
      for (PooledReader& r : sp->idle_readers) {
        if (r.in_snapshot && now - r.since >= kSnapshotMaxAge) {
          (void)r.conn->Exec("COMMIT");
          r.in_snapshot = false;
        }
      }
    }
  }
}

int64_t Bank::Impl::Now() const {
  if (opts.now_ms) return opts.now_ms();
  return std::chrono::duration_cast<std::chrono::milliseconds>(
             std::chrono::system_clock::now().time_since_epoch())
      .count();
}

Status Bank::Impl::CheckWritable() const {
  if (opts.read_only) return Status::FailedPrecondition("bank " + dir + " is open read-only");
  return Status::Ok();
}

StatusOr<Bank::Impl::ReadConn> Bank::Impl::Reader(uint32_t i) const {
  ShardHandle* s = shards[i].get();
  if (!s->unusable.ok()) return s->unusable;
  PooledReader r;
  {
    std::lock_guard lk(s->read_mu);
    if (!s->idle_readers.empty()) {
      r = std::move(s->idle_readers.back());
      s->idle_readers.pop_back();
    }
  }
  if (r.conn == nullptr) {
    auto c = OpenReader(s->path, opts.busy_timeout_ms);
    if (!c.ok()) return c.status();
    r.conn = std::move(c).value();
  }
  const uint64_t gen = s->generation.load();
  const auto now = std::chrono::steady_clock::now();
  if (r.in_snapshot && (r.generation != gen || now - r.since >= kSnapshotMaxAge)) {
    (void)r.conn->Exec("COMMIT");
    r.in_snapshot = false;
  }
  if (!r.in_snapshot) {
    VISA_RETURN_IF_ERROR(r.conn->Exec("BEGIN"));
    r.in_snapshot = true;
    r.since = now;
    r.generation = gen;
  }
  return ReadConn(s, std::move(r));
}

uint32_t Bank::Impl::ShardIndexOf(std::string_view key) const { return ShardOf(key, n); }

ShardHandle& Bank::Impl::ShardOfKey(std::string_view key) const {
  return *shards[ShardIndexOf(key)];
}

// ---- Open

Bank::Bank(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
Bank::~Bank() = default;

uint32_t Bank::shard_count() const { return impl_->n; }
bool Bank::read_only() const { return impl_->opts.read_only; }
const std::string& Bank::bank_id() const { return impl_->bank_id; }
std::vector<std::string> Bank::unusable_shards() const {
  std::vector<std::string> out;
  for (const auto& s : impl_->shards) {
    if (!s->unusable.ok()) out.push_back(s->unusable.message());
  }
  return out;
}
uint64_t Bank::ChangeStamp(uint32_t shard) const { return impl_->shards[shard]->generation.load(); }
const std::string& Bank::dir() const { return impl_->dir; }
std::string Bank::ShardPath(uint32_t i) const {
  return (std::filesystem::path(impl_->dir) / internal::ShardFileName(i, impl_->n)).string();
}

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
        VISA_RETURN_IF_ERROR(u.Run("replace " + crop.audit_key));
      } else {
        Stmt ins = w.Prepare(InsertCropSql());
        ins.BindText(1, crop.audit_key);
        ins.BindInt(2, now);
        internal::BindCrop(ins, 3, crop, &packed);
        VISA_RETURN_IF_ERROR(ins.Run("enqueue " + crop.audit_key));
        id = w.LastInsertRowid();
      }
      Stmt img = w.Prepare("INSERT OR REPLACE INTO images(item_id, jpeg) VALUES(?1, ?2)");
      img.BindInt(1, *id);
      img.BindBlobRef(2, crops[i].jpeg);
      VISA_RETURN_IF_ERROR(img.Run("store image of " + crop.audit_key));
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
    Stmt q = w.Prepare("SELECT id FROM items WHERE state = 0 ORDER BY id LIMIT ?1");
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

// Why an UPDATE guarded by state matched nothing: NOT_FOUND or FAILED_PRECONDITION.
Status ExplainNoChange(Connection& w, std::string_view key, std::string_view wanted) {
  Stmt q = w.Prepare("SELECT state FROM items WHERE audit_key = ?1");
  q.BindText(1, key);
  StepResult r = q.Step();
  if (r == StepResult::kError) return q.error("look up");
  if (r == StepResult::kDone)
    return Status::NotFound("no crop with key '" + std::string(key) + "'");
  int64_t st = q.Int(0);
  std::string name = st >= 0 && st <= 3 ? std::string(CropStateName(static_cast<CropState>(st)))
                                        : std::to_string(st);
  return Status::FailedPrecondition("crop '" + std::string(key) + "' is " + name + ", not " +
                                    std::string(wanted));
}

}  // namespace

namespace {

// Runs a constant UPDATE of one key's state (?1 key, ?2 error) in its own transaction;
// `wanted` names the states it applies to, for the error when none matched.
Status UpdateItemState(Bank::Impl& impl, std::string_view key, std::string_view error,
                       const char* sql, std::string_view wanted) {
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
  VISA_RETURN_IF_ERROR(u.Run("update crop state"));
  if (w.Changes() == 0) return ExplainNoChange(w, key, wanted);
  return txn.Commit();
}

}  // namespace

Status Bank::ReleaseLease(std::string_view key, std::string_view error, bool refund_attempt) {
  return UpdateItemState(*impl_, key, error,
                         refund_attempt
                             ? "UPDATE items SET state = 0, lease_expiry_ms = NULL, error = ?2, "
                               "attempts = max(attempts - 1, 0) WHERE audit_key = ?1 AND state = 1"
                             : "UPDATE items SET state = 0, lease_expiry_ms = NULL, error = ?2 "
                               "WHERE audit_key = ?1 AND state = 1",
                         "leased");
}

Status Bank::MarkFailed(std::string_view key, std::string_view error) {
  AuditRecord failure;
  failure.crop.audit_key = std::string(key);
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
  static const std::string kSql =
      "UPDATE items SET state = 3, lease_expiry_ms = NULL, error = ?2, " +
      internal::ParamAssignments(internal::AuditColumns(), 3) +
      " WHERE audit_key = ?1 AND state IN (0, 1, 3)";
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
  VISA_RETURN_IF_ERROR(u.Run("mark " + r.key() + " failed"));
  if (w.Changes() == 0) return ExplainNoChange(w, r.key(), "pending or leased");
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
  // The failure records go with the failed state: a pending crop has no audit.
  static const std::string kSql = "UPDATE items SET state = 0, attempts = ?1, " +
                                  internal::NullAssignments(internal::AuditColumns()) +
                                  " WHERE state = 3";
  return UpdateEveryShard(impl_->shards, kSql.c_str(), 0);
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
    std::vector<std::string> expired;
    {
      Stmt q = w.Prepare(
          "SELECT audit_key FROM items WHERE state = 1 AND (lease_expiry_ms IS NULL OR "
          "lease_expiry_ms <= ?1)");
      q.BindInt(1, now);
      StepResult r;
      while ((r = q.Step()) == StepResult::kRow) expired.push_back(q.Text(0));
      if (r == StepResult::kError) return q.error("find expired leases");
    }
    for (const std::string& key : expired) {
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

// ---- audits

Status Bank::CommitAudits(const std::vector<AuditRecord>& audits) {
  StatusOr<PutReport> r = PutAudits(audits, ConflictPolicy::kReplace);
  return r.status();
}

namespace {

// Writes audits[i] for every i of `rows` (all of one shard) in one transaction.
StatusOr<PutReport> PutIntoShard(ShardHandle& shard, const std::vector<AuditRecord>& audits,
                                 const std::vector<size_t>& rows, ConflictPolicy policy,
                                 bool keep_images) {
  ShardWriter sw(shard);
  Connection& w = sw.conn();
  WriteTxn txn(w);
  VISA_RETURN_IF_ERROR(txn.status());
  PutReport part;
  std::string crop_blob, audit_blob;  // packed columns, reused row after row
  for (size_t i : rows) {
    const AuditRecord& r = audits[i];
    if (policy == ConflictPolicy::kPreferValidThenNewer) {
      Stmt q = w.Prepare("SELECT status, completed_ms FROM items WHERE audit_key = ?1");
      q.BindText(1, r.key());
      StepResult st = q.Step();
      if (st == StepResult::kError) return q.error("look up " + r.key());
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
  const std::vector<StatusOr<PutReport>> parts = internal::WriteShards<StatusOr<PutReport>>(
      by_shard,
      [&](uint32_t sh) {
        return PutIntoShard(*impl_->shards[sh], audits, by_shard[sh], policy,
                            impl_->opts.keep_images);
      },
      [](const StatusOr<PutReport>& p) { return p.ok(); }, PutReport{});
  PutReport report;
  for (const StatusOr<PutReport>& part : parts) {
    if (!part.ok()) return part.status();
    report.inserted += part->inserted;
    report.replaced += part->replaced;
    report.kept_existing += part->kept_existing;
  }
  return report;
}

// ---- runs

StatusOr<std::string> Bank::BeginRun(const RunInfo& info) {
  VISA_RETURN_IF_ERROR(impl_->CheckWritable());
  RunInfo run = info;
  if (run.started_unix_ms == 0) run.started_unix_ms = impl_->Now();
  if (run.run_id.empty()) run.run_id = NewRunId(run.started_unix_ms);
  StatusOr<std::vector<RunInfo>> existing = Runs();
  if (!existing.ok()) return existing.status();
  for (const RunInfo& r : *existing) {
    if (r.run_id == run.run_id) return Status::AlreadyExists("run '" + run.run_id + "' exists");
  }
  VISA_RETURN_IF_ERROR(PutRuns({run}));
  return run.run_id;
}

Status Bank::EndRun(std::string_view run_id, int64_t enqueued, int64_t committed, int64_t failed) {
  VISA_RETURN_IF_ERROR(impl_->CheckWritable());
  const int64_t now = impl_->Now();
  for (const auto& sp : impl_->shards) {
    ShardWriter sw(*sp);
    Connection& w = sw.conn();
    Stmt u = w.Prepare(
        "UPDATE runs SET ended_ms = ?2, enqueued = ?3, committed = ?4, failed = ?5 "
        "WHERE run_id = ?1");
    u.BindText(1, run_id);
    u.BindInt(2, now);
    u.BindInt(3, enqueued);
    u.BindInt(4, committed);
    u.BindInt(5, failed);
    VISA_RETURN_IF_ERROR(u.Run("end run"));
    if (w.Changes() == 0) return Status::NotFound("no run '" + std::string(run_id) + "'");
  }
  return Status::Ok();
}

Status Bank::PutRuns(const std::vector<RunInfo>& runs) {
  VISA_RETURN_IF_ERROR(impl_->CheckWritable());
  for (const auto& sp : impl_->shards) {
    ShardWriter sw(*sp);
    Connection& w = sw.conn();
    WriteTxn txn(w);
    VISA_RETURN_IF_ERROR(txn.status());
    for (const RunInfo& r : runs) {
      if (r.run_id.empty()) return Status::InvalidArgument("runs: empty run_id");
      Stmt ins = w.Prepare(
          "INSERT OR IGNORE INTO runs(run_id, model, endpoint, prompt_version, started_ms, "
          "ended_ms, enqueued, committed, failed) VALUES(?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9)");
      ins.BindText(1, r.run_id);
      ins.BindText(2, r.model);
      ins.BindText(3, r.endpoint);
      ins.BindText(4, r.prompt_version);
      ins.BindInt(5, r.started_unix_ms);
      if (r.ended_unix_ms)
        ins.BindInt(6, r.ended_unix_ms);
      else
        ins.BindNull(6);
      ins.BindInt(7, r.enqueued);
      ins.BindInt(8, r.committed);
      ins.BindInt(9, r.failed);
      VISA_RETURN_IF_ERROR(ins.Run("add run"));
    }
    VISA_RETURN_IF_ERROR(txn.Commit());
  }
  return Status::Ok();
}

// ---- maintenance

Status Bank::Checkpoint() {
  VISA_RETURN_IF_ERROR(impl_->CheckWritable());
  for (const auto& sp : impl_->shards) {
    ShardWriter sw(*sp);
    VISA_RETURN_IF_ERROR(sw.conn().Exec("PRAGMA wal_checkpoint(TRUNCATE)"));
  }
  return Status::Ok();
}

StatusOr<int64_t> Bank::DiskBytes() const {
  int64_t total = 0;
  for (const auto& sp : impl_->shards) {
    for (const char* suffix : {"", "-wal"}) {
      std::error_code ec;
      auto size = std::filesystem::file_size(sp->path + suffix, ec);
      if (!ec) total += static_cast<int64_t>(size);
    }
  }
  return total;
}

}  // namespace visa::storage

// Bank: opening helpers, the reader pool and its reaper (bank_impl.h), the accessors and
// maintenance. The queue is in bank_queue.cc, audit writes in bank_writes.cc, runs in
// bank_runs.cc, reads in bank_reads.cc, Open itself in bank_open.cc.
#include "storage/bank.h"

#include <sqlite3.h>

#include <algorithm>
#include <atomic>
#include <filesystem>
#include <thread>

#include "core/shard.h"
#include "storage/bank_impl.h"
#include "storage/schema.h"
#include "storage/shard_files.h"

namespace visa::storage {

namespace {

constexpr size_t kMaxIdleReaders = 8;

}  // namespace

void BindOptError(Stmt& s, int i, std::string_view error) {
  if (error.empty())
    s.BindNull(i);
  else
    s.BindText(i, error);
}

StatusOr<std::unique_ptr<Connection>> OpenReader(const std::string& path, int busy_timeout_ms) {
  auto c = Connection::Open(path, OpenMode::kReadOnly, busy_timeout_ms);
  if (!c.ok()) return c.status();
  VISA_RETURN_IF_ERROR((*c)->Exec(internal::kReaderPragmas));
  return c;
}

std::string_view CropStateName(CropState s) {
  static constexpr std::string_view k[] = {"pending", "leased", "done", "failed", "held"};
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
  MutexLock lk(&shard_->read_mu);
  if (shard_->idle_readers.size() < kMaxIdleReaders) {
    shard_->idle_readers.push_back(std::move(r_));
  }
}

Bank::Impl::~Impl() {
  {
    MutexLock lk(&reaper_mu_);
    stopping_ = true;
  }
  reaper_cv_.NotifyAll();
  if (reaper_.joinable()) reaper_.join();
  // Closing a shard's last connection checkpoints its WAL into the shard file (a copy and an
  // fsync: about 60 ms a shard after a run here, 5% of a 5 s `visa audit`), so the shards are
  // closed at once, a few threads taking them in turn, rather than one after another.
  if (shards.size() < 2) return;
  std::atomic<size_t> next{0};
  auto close = [this, &next] {
    for (size_t i; (i = next.fetch_add(1)) < shards.size();) {
      // The writer last: only the last connection to close checkpoints, and only a writer can.
      ShardHandle& s = *shards[i];
      s.checkpointer.reset();
      s.watcher.reset();
      {
        MutexLock r(&s.read_mu);
        s.idle_readers.clear();
      }
      MutexLock w(&s.write_mu);
      s.writer.reset();
    }
  };
  std::vector<std::thread> closers;
  for (size_t t = 0; t < std::min<size_t>(shards.size(), 8); ++t) closers.emplace_back(close);
  for (std::thread& t : closers) t.join();
}

void Bank::Impl::StartReaper() {
  reaper_ = std::thread([this] { ReapLoop(); });
}

namespace {

int WalHook(void* shard, sqlite3* db, const char* name, int frames) {
  static_cast<ShardHandle*>(shard)->wal_frames.store(frames, std::memory_order_relaxed);
  // What SQLite's auto-checkpoint would do, now only when the reaper has fallen behind.
  if (frames >= kInlineCheckpointFrames) {
    sqlite3_wal_checkpoint_v2(db, name, SQLITE_CHECKPOINT_PASSIVE, nullptr, nullptr);
  }
  return SQLITE_OK;
}

}  // namespace

void Bank::Impl::InstallWalHook(ShardHandle& s) {
  MutexLock w(&s.write_mu);
  if (s.writer != nullptr) sqlite3_wal_hook(s.writer->db(), WalHook, &s);
}

void Bank::Impl::MaybeCheckpoint(ShardHandle& s, std::chrono::steady_clock::time_point now) {
  if (opts.read_only || !s.unusable.ok()) return;
  const uint64_t gen = s.generation.load();
  if (gen != s.seen_generation) {
    s.seen_generation = gen;
    s.seen_since = now;
  }
  int frames = s.wal_frames.load(std::memory_order_relaxed);
  // Once per state of the shard: a checkpoint that readers kept from finishing is tried again
  // after the next write, not every period.
  if (frames == 0 || gen == s.checkpointed_generation) return;
  if (frames < kBackgroundCheckpointFrames && now - s.seen_since < kIdleCheckpointAfter) return;
  if (s.checkpointer == nullptr) {
    auto c =
        internal::Connection::Open(s.path, internal::OpenMode::kReadWrite, opts.busy_timeout_ms);
    if (!c.ok()) return;  // tried again next period; the writer checkpoints inline meanwhile
    if (!(*c)->Exec(SyncPragma(opts.durability)).ok()) return;
    s.checkpointer = std::move(c).value();
  }
  int log = 0, copied = 0;
  const int rc = sqlite3_wal_checkpoint_v2(s.checkpointer->db(), nullptr, SQLITE_CHECKPOINT_PASSIVE,
                                           &log, &copied);
  s.checkpointed_generation = gen;
  // All of it copied: nothing to do until the next commit (whose hook sets the count again).
  if (rc == SQLITE_OK && copied >= log) s.wal_frames.compare_exchange_strong(frames, 0);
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
  MutexLock lk(&reaper_mu_);
  for (const auto& sp : shards) WatchForeignCommits(*sp);  // the baseline
  for (;;) {
    // Every kSnapshotMaxAge until stopped (a wake-up that is not the stop waits on).
    const auto deadline = std::chrono::steady_clock::now() + kSnapshotMaxAge;
    while (!stopping_ && reaper_cv_.WaitUntil(&reaper_mu_, deadline)) {
    }
    if (stopping_) return;
    const auto now = std::chrono::steady_clock::now();
    for (const auto& sp : shards) WatchForeignCommits(*sp);
    for (const auto& sp : shards) MaybeCheckpoint(*sp, now);
    for (const auto& sp : shards) {
      MutexLock rl(&sp->read_mu);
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
    MutexLock lk(&s->read_mu);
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

uint32_t Bank::Impl::ShardIndexOf(std::string_view key) const { return ShardOfAuditKey(key, n); }

ShardHandle& Bank::Impl::ShardOfKey(std::string_view key) const {
  return *shards[ShardIndexOf(key)];
}

// ---- Open

Bank::Bank(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
Bank::~Bank() = default;

uint32_t Bank::shard_count() const { return impl_->n; }
bool Bank::read_only() const { return impl_->opts.read_only; }
const std::string& Bank::bank_id() const { return impl_->bank_id; }
bool Bank::has_manifest() const { return impl_->has_manifest; }
std::vector<std::string> Bank::unusable_shards() const {
  std::vector<std::string> out;
  for (const auto& s : impl_->shards) {
    if (!s->unusable.ok()) out.push_back(s->unusable.message());
  }
  return out;
}
std::vector<std::string> Bank::unverified_shards() const {
  std::vector<std::string> out;
  for (const auto& s : impl_->shards) {
    if (!s->unverified.ok()) out.push_back(s->unverified.message());
  }
  return out;
}
uint64_t Bank::ChangeStamp(uint32_t shard) const { return impl_->shards[shard]->generation.load(); }
const std::string& Bank::dir() const { return impl_->dir; }
std::string Bank::ShardPath(uint32_t i) const {
  return (std::filesystem::path(impl_->dir) / internal::ShardFileName(i, impl_->n)).string();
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

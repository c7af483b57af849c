// Internals of storage/bank.h shared by its implementation files: bank.cc (the reader pool,
// accessors, maintenance), bank_open.cc, bank_queue.cc, bank_writes.cc, bank_runs.cc and
// bank_reads.cc (reads, listing, diagnostics). Not part of the API.
//
// Locking: each shard has one writer connection, used only through a ShardWriter (which holds
// `write_mu`), and a pool of read-only connections handed out under `read_mu` (a connection
// belongs to one thread while borrowed). A reader never takes `write_mu`, so reads never wait
// for writes (WAL mode). The locked members carry clang's thread-safety annotations
// (core/mutex.h), checked by -Wthread-safety in the clang builds.
//
// Read snapshots: starting an SQLite read transaction costs two lock system calls on the -shm
// file, more than a point lookup itself. So a pooled reader keeps its read transaction (its
// snapshot) open for up to kSnapshotMaxAge and reuses it, unless a write through this Bank
// has committed to the shard since (the shard's `generation` moved): reads therefore see every
// write made through this Bank at once. The reaper thread, every kSnapshotMaxAge, ends snapshots
// of idle readers (so that a snapshot never holds back the write-ahead log's checkpoint for
// long) and asks each shard's watcher connection for `PRAGMA data_version`, which moves when
// any other connection (another process's included) has committed; when it moved, the reaper
// bumps `generation` too. So `generation` (Bank::ChangeStamp) moves within one reaper period of
// any commit, and a read that starts after it moved sees that commit.
#ifndef VISA_STORAGE_BANK_IMPL_H_
#define VISA_STORAGE_BANK_IMPL_H_

#include <atomic>
#include <chrono>
#include <memory>
#include <string>
#include <string_view>
#include <thread>
#include <vector>

#include "core/mutex.h"
#include "core/thread_annotations.h"
#include "storage/bank.h"
#include "storage/sqlite_db.h"

namespace visa::storage {

// The implementation files name sqlite_db.h's types unqualified.
using internal::Connection;
using internal::OpenMode;
using internal::StepResult;
using internal::Stmt;
using internal::WriteTxn;

inline constexpr std::chrono::milliseconds kSnapshotMaxAge = kChangeStampPeriod;

// WAL checkpoints (copying the WAL's pages into the shard file, with an fsync of each) run on
// the reaper, on a connection of their own, off the writers' path: a commit checkpointed
// inline only past kInlineCheckpointFrames (when the reaper falls behind), so a commit seldom
// stalls on a checkpoint's I/O, and the WAL stays small (a close, which checkpoints what is
// left, is quick). The reaper checkpoints a shard once its WAL holds
// kBackgroundCheckpointFrames, or once it has had no write for kIdleCheckpointAfter.
// The synchronous setting of a shard's writing connections (the writer's and the reaper's
// checkpointer, whose checkpoint syncs as the setting says).
inline const char* SyncPragma(Durability d) {
  return d == Durability::kFull ? "PRAGMA synchronous=FULL" : "PRAGMA synchronous=NORMAL";
}

inline constexpr int kBackgroundCheckpointFrames = 1024;  // 4 MiB of 4 KiB pages
inline constexpr int kInlineCheckpointFrames = 8192;
inline constexpr std::chrono::milliseconds kIdleCheckpointAfter{500};

struct PooledReader {
  std::unique_ptr<internal::Connection> conn;
  bool in_snapshot = false;  // a read transaction is open
  std::chrono::steady_clock::time_point since;
  uint64_t generation = 0;  // the shard's generation when the snapshot began
};

struct ShardHandle {
  uint32_t index = 0;
  std::string path;
  // Not OK: the shard was left out by a salvage open (why); it has no connections.
  Status unusable;
  // Not OK: a salvage open could not read the shard's identity (its meta table is on a damaged
  // page) and reads it anyway, by its file name alone (why).
  Status unverified;
  Mutex write_mu;
  // Null when read-only.
  std::unique_ptr<internal::Connection> writer VISA_GUARDED_BY(write_mu);
  std::atomic<uint64_t> generation{0};  // bumped after every write through writer
                                        // and by the reaper after a foreign commit
  // The reaper's own read-only connection and the last data_version it read (reaper only).
  std::unique_ptr<internal::Connection> watcher;
  int64_t data_version = -1;
  // Frames in the WAL after the writer's last commit (set by its WAL hook, InstallWalHook);
  // 0 once the reaper has checkpointed them all.
  std::atomic<int> wal_frames{0};
  // The reaper's read-write connection for background checkpoints, opened when first needed,
  // and the shard's generation at its last checkpoint and when it last saw it move (reaper
  // only). Closed before the writer (declared after it), which must close last.
  std::unique_ptr<internal::Connection> checkpointer;
  uint64_t checkpointed_generation = 0;
  uint64_t seen_generation = 0;
  std::chrono::steady_clock::time_point seen_since{};
  Mutex read_mu;
  std::vector<PooledReader> idle_readers VISA_GUARDED_BY(read_mu);
};

// Exclusive use of a shard's writer: holds its write_mu for its scope; bumps the shard's
// generation when done (after the caller's transaction, declared later, has committed or
// rolled back).
class VISA_SCOPED_CAPABILITY ShardWriter {
 public:
  explicit ShardWriter(ShardHandle& s) VISA_ACQUIRE(s.write_mu) : shard_(s) {
    shard_.write_mu.Lock();
  }
  ~ShardWriter() VISA_RELEASE() {
    shard_.generation.fetch_add(1);  // still under write_mu
    shard_.write_mu.Unlock();
  }
  ShardWriter(const ShardWriter&) = delete;
  ShardWriter& operator=(const ShardWriter&) = delete;
  // write_mu is held for this object's life, which the analysis cannot follow into a member.
  internal::Connection& conn() VISA_NO_THREAD_SAFETY_ANALYSIS { return *shard_.writer; }

 private:
  ShardHandle& shard_;
};

class Bank::Impl {
 public:
  // A read-only connection borrowed from a shard's pool, inside a current snapshot; returned
  // to the pool on destruction.
  class ReadConn {
   public:
    ReadConn(ShardHandle* s, PooledReader r) : shard_(s), r_(std::move(r)) {}
    ReadConn(ReadConn&& o) noexcept : shard_(o.shard_), r_(std::move(o.r_)) { o.r_.conn = nullptr; }
    ReadConn& operator=(ReadConn&&) = delete;
    ~ReadConn();
    internal::Connection& operator*() { return *r_.conn; }
    internal::Connection* operator->() { return r_.conn.get(); }

   private:
    ShardHandle* shard_;
    PooledReader r_;
  };

  ~Impl();

  std::string dir;
  BankOptions opts;
  uint32_t n = 0;
  std::string bank_id;
  bool has_manifest = false;  // bank-manifest.json is there (read by the open, or written by it)
  std::vector<std::unique_ptr<ShardHandle>> shards;
  std::atomic<uint32_t> lease_turn{0};
  mutable Mutex policy_mu;
  ReauditPolicy policy VISA_GUARDED_BY(policy_mu);

  ReauditPolicy Policy() const VISA_EXCLUDES(policy_mu);

  int64_t Now() const;
  // False for a shard a salvage open left out (whole-bank reads skip it).
  bool Usable(uint32_t shard) const { return shards[shard]->unusable.ok(); }
  Status CheckWritable() const;
  StatusOr<ReadConn> Reader(uint32_t shard) const;
  ShardHandle& ShardOfKey(std::string_view key) const;
  uint32_t ShardIndexOf(std::string_view key) const;
  // The full record of `key` through connection c; NOT_FOUND when not audited. An instance key
  // gives the instance's chosen audit; with `row_of_key`, the audit of the key's own row (view
  // 0's, for an instance key: what an all-views page lists).
  static StatusOr<AuditRecord> Lookup(internal::Connection& c, std::string_view key,
                                      bool row_of_key = false);
  // The records of `keys` (any shards, Lookup each), grouped per shard: BatchGet, and List.
  StatusOr<BatchGetResult> LookupMany(const std::vector<std::string>& keys, bool row_of_key) const;

  // Starts the thread that ends idle snapshots and checkpoints in the background; called once
  // by Open.
  void StartReaper();
  // Makes s's writer record its WAL size in s.wal_frames after each commit, checkpointing
  // inline only past kInlineCheckpointFrames (it replaces SQLite's auto-checkpoint).
  static void InstallWalHook(ShardHandle& s);

 private:
  void ReapLoop() VISA_EXCLUDES(reaper_mu_);
  // Bumps s.generation when s's data_version moved since the last call (reaper thread only).
  void WatchForeignCommits(ShardHandle& s);
  // A PASSIVE checkpoint of s when its WAL is large or the shard is idle (reaper thread only).
  void MaybeCheckpoint(ShardHandle& s, std::chrono::steady_clock::time_point now);

  Mutex reaper_mu_;
  CondVar reaper_cv_;
  bool stopping_ VISA_GUARDED_BY(reaper_mu_) = false;
  std::thread reaper_;
};

// Recomputes the chosen audit of `instance_key` (items.chosen_of) and applies `policy`: releases
// the view it says to release; with `reconcile`, first holds again the pending views it would not
// have released. Through the shard's writer, inside the caller's transaction (bank_views.cc).
Status SettleInstance(internal::Connection& w, std::string_view instance_key,
                      const ReauditPolicy& policy, bool reconcile);

// Binds `error` to parameter i, NULL when empty (the items.error column).
void BindOptError(internal::Stmt& s, int i, std::string_view error);

// A read-only connection with schema.h's kReaderPragmas.
StatusOr<std::unique_ptr<internal::Connection>> OpenReader(const std::string& path,
                                                           int busy_timeout_ms);

// Page tokens of Bank::List: "v1:" + the last key returned.
std::string EncodePageToken(const std::string& last_key);
StatusOr<std::string> DecodePageToken(std::string_view token);

}  // namespace visa::storage

#endif  // VISA_STORAGE_BANK_IMPL_H_

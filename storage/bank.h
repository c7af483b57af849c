// The audit bank: a directory of N SQLite shard files holding the crop queue, the audits and
// the run log. A key lives in shard ShardOf(key, N) (core/shard.h) forever; N is fixed when the
// bank is created and recorded in every shard. docs/storage.md describes the files.
//
//   BankOptions o;
//   o.create_shards = 4;                               // create with 4 shards if absent
//   StatusOr<std::unique_ptr<Bank>> bank = Bank::Open("bank/", o);
//   if (!bank.ok()) return bank.status();
//   auto results = (*bank)->Enqueue({{crop, jpeg_bytes}}, /*replace=*/false);
//   auto leased = (*bank)->LeasePending(32, std::chrono::minutes(10));
//   ... audit each leased crop ...
//   Status s = (*bank)->CommitAudits(records);         // stores audits, marks crops done
//   StatusOr<AuditRecord> a = (*bank)->GetAudit(key); // NOT_FOUND when not audited
//
// The queue: a view k >= 1 of an instance starts held (storage/reaudit.h releases it to pending);
// a crop is pending -> leased (LeasePending) -> done (CommitAudits) or back to
// pending (ReleaseLease, lease expiry) or failed (MarkFailed, which stores a record of status
// failed with the reason; RetryFailed makes failed crops pending again, without a record). A lease
// that expires (the worker died) returns to pending when the bank is opened and whenever
// ExpireLeases() is called. Every lease counts one attempt.
//
// Durability: every method that writes returns only after its transaction committed. With
// Durability::kNormal (synchronous=NORMAL, the default) a committed transaction survives the
// process being killed at any moment; after a power loss or OS crash the last transactions
// may roll back, but the bank is never corrupt. Durability::kFull (synchronous=FULL) syncs the
// log at every commit, so a committed transaction survives power loss too, at the cost of one
// disk sync per write call. Writes to several shards commit one transaction per shard: a
// batch spanning shards is atomic per shard, and retrying a failed batch is always safe (every
// write here is idempotent).
//
// JPEG bytes: kept while the crop waits or is leased; deleted in the transaction that commits
// its audit (unless BankOptions::keep_images), so a finished bank holds only audit rows. A
// file-backed crop (CropToEnqueue::store_image false) has none: its bytes stay in its file.
//
// Creation is explicit and whole: only Open with create_shards makes a bank, only in a directory
// that holds no shard file, and it writes every shard (schema, meta, a random bank id shared by
// all of them, a random shard id each) and the bank manifest (storage/bank_manifest.h: the bank
// id, the shard count, each shard's id) under a staging name before linking them into place, so
// a bank is never seen half made. Opening never creates, empties or migrates-from-nothing a
// shard of an existing bank: a shard file that is missing, empty (0 bytes, or no bank data),
// another bank's (its bank id or shard id is not the manifest's) or not a database is refused
// with an error naming the file and the way out (restore it from a backup, or `visa merge
// --salvage` the other shards into a new bank).
//
// Errors (visa::Status): INVALID_ARGUMENT for bad input, naming the field ("audits[3].crop.
// audit_key: empty"); FAILED_PRECONDITION for a shard-count or schema mismatch, a missing,
// empty or foreign shard, or a write to a read-only bank; RESOURCE_EXHAUSTED when the disk is
// full (SQLITE_FULL); ALREADY_EXISTS for the same key with another image;
// NOT_FOUND for an absent key; UNAVAILABLE when another writer keeps the bank busy past the
// busy timeout (retry); DATA_LOSS for a corrupt file (or a failed quick_check at open); INTERNAL
// for another I/O error. A write that fails for the disk (RESOURCE_EXHAUSTED, INTERNAL,
// DATA_LOSS, UNAVAILABLE) changed nothing: the transaction rolled back.
//
// Thread safety: one Bank is safe for concurrent use from any number of threads without
// external locking. Writes to one shard are serialized (a mutex per shard in this process,
// SQLite's write lock across processes); reads use separate read-only connections in WAL
// mode and never wait for a writer, in this process or another. Several processes may open
// the same bank at once (one writing at a time per shard, any number reading); a writable open
// is refused (FAILED_PRECONDITION) on a network or FUSE filesystem (storage/filesystem_kind.h:
// WAL does not work over NFS), a read-only one there opens the shards immutable.
#ifndef VISA_STORAGE_BANK_H_
#define VISA_STORAGE_BANK_H_

#include <array>
#include <chrono>
#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "core/records.h"
#include "core/status.h"
#include "storage/bank_stats.h"
#include "storage/reaudit.h"

namespace visa::storage {

// kHeld: a view k >= 1 of an instance (core/view_key.h), stored but never leased until the
// re-audit policy (storage/reaudit.h, SetReauditPolicy) releases it to pending.
enum class CropState : uint8_t { kPending = 0, kLeased = 1, kDone = 2, kFailed = 3, kHeld = 4 };
// "pending", "leased", "done", "failed", "held"
std::string_view CropStateName(CropState s);

// How often a Bank looks for commits made by other processes (Bank::ChangeStamp).
inline constexpr std::chrono::milliseconds kChangeStampPeriod{20};

enum class Durability {
  kNormal,  // synchronous=NORMAL: survives a process crash
  kFull,    // synchronous=FULL: survives power loss
};

struct BankOptions {
  // When the directory holds no bank: create one with this many shards (>= 1); 0 = do not
  // create (opening a missing bank is NOT_FOUND). When a bank exists and this is non-zero, it
  // must equal the recorded shard count (FAILED_PRECONDITION otherwise).
  uint32_t create_shards = 0;
  // When non-zero, the bank must have exactly this many shards (FAILED_PRECONDITION
  // otherwise); 0 accepts whatever the bank records.
  uint32_t expect_shards = 0;
  // Open without ever writing: writes fail with FAILED_PRECONDITION; expired leases stay.
  bool read_only = false;
  Durability durability = Durability::kNormal;
  // How long a write waits for another process's write lock before UNAVAILABLE.
  int busy_timeout_ms = 10000;
  // Keep JPEG bytes after a crop's audit is committed (default: drop them).
  bool keep_images = false;
  // Clock in Unix milliseconds (tests pass a fake one); null = the system clock.
  std::function<int64_t()> now_ms;
  // PRAGMA quick_check on every shard at open (reads every page: about a second per GB); a
  // shard that fails it is refused (DATA_LOSS naming the file). `visa serve` sets it.
  bool quick_check = false;
  // Read-only opens only: leave out the shards that are missing, empty, foreign or corrupt
  // instead of refusing the bank (Bank::unusable_shards lists them). Reads over the whole bank
  // skip them; a key of such a shard is FAILED_PRECONDITION. A shard whose identity alone is
  // unreadable (its meta table on a damaged page) is read, by its file name, and listed by
  // Bank::unverified_shards. For `visa merge --salvage` and `visa check`.
  bool salvage = false;
};

// A crop to enqueue: its record and the image file's bytes, a JPEG or a PNG (checked by
// signature and hash here; the server's intake has decoded it).
struct CropToEnqueue {
  CropRecord crop;
  std::string jpeg;  // JPEG or PNG bytes (the name is older than PNG support)
  // false: the bytes are checked as above but not stored (no images row): the crop is
  // file-backed, and whoever leases it reads them again from the crop's file (`visa audit`
  // reads image_path under its manifest's directory and checks them against image_hash).
  bool store_image = true;
};

enum class EnqueueOutcome : uint8_t {
  kAccepted,      // new key: queued as pending
  kAlreadyKnown,  // same key and same image hash already in the bank: nothing changed
  kReplaced,      // same key, other image, replace asked: re-queued as pending, old audit gone
  kRejected,      // not stored; `status` says why
};
std::string_view EnqueueOutcomeName(EnqueueOutcome o);

struct EnqueueResult {
  EnqueueOutcome outcome = EnqueueOutcome::kRejected;
  // OK unless rejected: INVALID_ARGUMENT (bad record or image, naming the field) or
  // ALREADY_EXISTS (same key, different image hash, replace not asked).
  Status status;
};

// A crop handed to a worker, with the bytes to send.
struct LeasedCrop {
  CropRecord crop;
  std::string jpeg;  // empty for a file-backed crop (CropToEnqueue::store_image false)
  int attempts = 0;  // leases so far, this one included
  int64_t lease_expiry_unix_ms = 0;  // after this the crop may be leased again
  int64_t created_unix_ms = 0;       // when first queued (put it in the AuditRecord)
};

struct StateCounts {
  int64_t pending = 0, leased = 0, done = 0, failed = 0;
  int64_t held = 0;  // views k >= 1 the re-audit policy has not released (maybe never will)
  int64_t total() const { return pending + leased + done + failed + held; }
  friend bool operator==(const StateCounts&, const StateCounts&) = default;
};

// Where a key stands in the bank (queue and audit), for diagnostics and the server's status.
struct ItemInfo {
  std::string audit_key;
  CropState state = CropState::kPending;
  int attempts = 0;
  std::string last_error;
  int64_t lease_expiry_unix_ms = 0;  // 0 unless leased
  bool has_audit = false;
  bool has_image = false;
};

// A stored audit that does not decode (a damaged row, or a record written before the bank
// enforced core/record_limits.h): reported with its key instead of failing the whole read.
struct UnreadableRecord {
  std::string audit_key;
  Status status;  // DATA_LOSS naming the key and what does not decode
  friend bool operator==(const UnreadableRecord&, const UnreadableRecord&) = default;
};

// What a salvage read (Bank::SalvageAudits) could not read in one shard: the audited rows on
// pages SQLite refuses (a damaged page).
struct LostRows {
  std::string shard_path;
  // Audited rows lost, by the shard's indexes (which live on other pages); when those cannot be
  // read either, the number of row ids refused (an upper bound: some may be no audit at all).
  int64_t audits = 0;
  bool exact = true;              // false: `audits` is the upper bound above
  std::vector<std::string> keys;  // the lost audits' keys, as far as the key index names them
  std::string why;                // what SQLite said, e.g. "database disk image is malformed"
};

struct BatchGetResult {
  std::vector<AuditRecord> found;            // in the order of the request (duplicates kept)
  std::vector<std::string> missing;          // keys with no audit, in the order of the request
  std::vector<UnreadableRecord> unreadable;  // keys whose audit does not decode, in order
};

// Filters for List; an empty/absent field matches everything. All given fields must match.
struct ListFilter {
  std::string scene_token;
  std::string sample_token;
  std::optional<AuditStatus> status;
  std::optional<ObjectClass> audited_class;     // the audit's nuScenes_class
  std::optional<ObjectClass> annotation_class;  // the dataset's class
  // false: one record per instance, its chosen audit (what trainers see), in instance-key
  // order, filters applied to that record. true: every audited view, in audit-key order, each
  // key its own row (merge, which must copy every view; `visa compare` per audit key).
  bool all_views = false;
};

struct ListPage {
  std::vector<AuditRecord> records;          // ascending audit_key (bytewise)
  std::string next_page_token;               // "" when there is nothing after this page
  std::vector<UnreadableRecord> unreadable;  // this page's keys whose audit does not decode
};

// How PutAudits resolves a key that already has an audit.
enum class ConflictPolicy {
  kReplace,               // the new record wins
  kOnlyWhileLeased,       // a worker's commit (CommitLeased): stored only while the key is
                          // leased with the record's image; otherwise dropped as stale
  kPreferValidThenNewer,  // merge/import: valid|repaired beat invalid beat failed; then the
                          // newer completed_unix_ms; on a tie the stored record stays
  kPreferValidThenNewerSameImage,  // import: as above, and a record whose crop has another
                                   // image_hash than the stored crop's is refused
                                   // (ALREADY_EXISTS naming the key): nothing of its shard's
                                   // batch is written
};

struct PutReport {
  int64_t inserted = 0;       // key had no audit (kReplace: every record stored)
  int64_t replaced = 0;       // an existing audit lost to the new one
  int64_t kept_existing = 0;  // the existing audit won; the new one was dropped
  // kOnlyWhileLeased: the keys whose record was dropped because the key was no longer leased
  // with the record's image (replaced, released or committed meanwhile), shard by shard.
  std::vector<std::string> stale;
};

// One `visa audit` or server run, logged in every shard.
struct RunInfo {
  std::string run_id;  // assigned by BeginRun when empty
  std::string model, endpoint, prompt_version;
  int64_t started_unix_ms = 0;  // BeginRun sets it to now when 0
  int64_t ended_unix_ms = 0;    // 0 while running, or when the run died
  int64_t enqueued = 0, committed = 0, failed = 0;
  friend bool operator==(const RunInfo&, const RunInfo&) = default;
};

class Bank {
 public:
  // Opens (or, with create_shards, creates) the bank in `dir`. On a writable open, leases that
  // have expired go back to pending, and a bank made before bank ids or manifests gets them
  // (its shards must agree on the bank id). Errors: NOT_FOUND (no bank and create_shards == 0),
  // FAILED_PRECONDITION (shard count differs; a shard is missing, empty, another bank's, or
  // recorded for another count or index; no manifest and shards that record different bank
  // ids, salvage or not; a manifest without shards; schema newer than this program; a
  // read-only open of a shard whose write-ahead log is unfinished), DATA_LOSS (not a database,
  // quick_check failed, or a manifest that does not parse), and INVALID_ARGUMENT (bad options).
  static StatusOr<std::unique_ptr<Bank>> Open(const std::string& dir, const BankOptions& options);
  ~Bank();
  Bank(const Bank&) = delete;
  Bank& operator=(const Bank&) = delete;

  uint32_t shard_count() const;
  bool read_only() const;
  // The random id written to every shard and the manifest at creation (32 hex digits); "" for a
  // bank made before bank ids and opened read-only since.
  const std::string& bank_id() const;
  // Whether the bank has its manifest (bank-manifest.json): false only for a bank made before
  // manifests and opened read-only since (a writable open writes it).
  bool has_manifest() const;
  // With BankOptions::salvage: why each left-out shard was left out (one message per shard,
  // naming its file); empty otherwise.
  std::vector<std::string> unusable_shards() const;
  // With BankOptions::salvage: the shards read although their identity (bank id, shard id)
  // could not be read, one message each naming the file; empty otherwise.
  std::vector<std::string> unverified_shards() const;
  // A number that moves after every commit to shard `shard` (< shard_count()): at once for
  // writes through this Bank, within kChangeStampPeriod for other connections' and processes'.
  // A read that starts after observing a stamp sees every commit that stamp reflects, so a
  // cache of reads may keep an entry while the stamp it was read under has not moved.
  uint64_t ChangeStamp(uint32_t shard) const;
  const std::string& dir() const;
  // The file of shard i, e.g. "<dir>/shard-00003-of-00016.sqlite".
  std::string ShardPath(uint32_t i) const;

  // ---- the queue

  // Queues crops as pending. One result per input, in order; the whole call fails only when
  // the bank cannot be written (then nothing of the failing shard's crops is stored). A crop
  // with an empty image_hash gets Hex64(Fnv1a64(jpeg)); a given hash must match the bytes.
  StatusOr<std::vector<EnqueueResult>> Enqueue(const std::vector<CropToEnqueue>& crops,
                                               bool replace);
  // Leases up to max_n pending crops (oldest first within a shard, shards taken in turn so
  // that every shard progresses), each for `lease`. Returns fewer (or none) when fewer are
  // pending.
  StatusOr<std::vector<LeasedCrop>> LeasePending(int max_n, std::chrono::milliseconds lease);
  // A leased crop back to pending (the worker gives up on this attempt), recording `error`.
  // refund_attempt: the attempt was not the crop's fault (the bank could not store its answer),
  // so the lease does not count. image_hash (when not empty) fences the release to the lease
  // of that image: a crop replaced meanwhile (Enqueue with replace) is left as it is. NOT_FOUND
  // for an unknown key; FAILED_PRECONDITION when the crop is not leased (with that image).
  Status ReleaseLease(std::string_view key, std::string_view error, bool refund_attempt = false,
                      std::string_view image_hash = {});
  // A pending or leased crop to failed, in one transaction with its audit record: status
  // failed, `error` the reason (e.g. "gave up after 3 leases: HTTP 500 ..."), so that every
  // crop that left the queue has exactly one record. The second form takes the record's
  // status (must be failed), error, audit fields, model, prompt_version, endpoint, latency,
  // tokens and completed time (0 = now); the crop, its attempts (leases) and created time are
  // the row's, and its JPEG is kept for RetryFailed. A non-empty failure.crop.image_hash fences
  // it to that image: a crop replaced meanwhile is left as it is. NOT_FOUND for an unknown key;
  // FAILED_PRECONDITION when it is done (or holds another image); INVALID_ARGUMENT for a
  // record that is not a failure.
  Status MarkFailed(std::string_view key, std::string_view error);
  Status MarkFailed(const AuditRecord& failure);
  // Failed crops back to pending (attempts restart at 0, their failure records are dropped);
  // returns how many.
  StatusOr<int64_t> RetryFailed();
  // Leases past their expiry back to pending; returns how many.
  StatusOr<int64_t> ExpireLeases();
  // The same, leaving the expired leases `keep` says yes to (work a worker still has in hand:
  // an answer on its way, or one waiting to be committed).
  StatusOr<int64_t> ExpireLeases(const std::function<bool(std::string_view key)>& keep);
  // Every lease back to pending, expired or not; returns how many. Only for a process that
  // knows no other worker holds leases on this bank (`visa serve` at start, holding the bank's
  // lock, audit/bank_lock.h): the leases it finds belong to a process that died.
  StatusOr<int64_t> ReleaseAllLeases();
  StatusOr<StateCounts> CountsByState() const;
  // Queue details of one key; NOT_FOUND when the bank does not know it.
  StatusOr<ItemInfo> GetItem(std::string_view key) const;

  // ---- audits

  // Stores each audit and marks its crop done (a key not queued before is added as done), in
  // one transaction per shard; the crop's JPEG is dropped in the same transaction. The stored
  // CropRecord is the one in the AuditRecord. Validates the whole batch first: nothing is
  // written when a record is invalid (INVALID_ARGUMENT naming "audits[i].field").
  Status CommitAudits(const std::vector<AuditRecord>& audits);
  // A worker's commit: CommitAudits fenced by the lease. A record is stored only while its key
  // is leased with the record's image (crop.image_hash); a key replaced while its lease was out
  // (its row pending with the new image, queued again), released, expired and re-leased with
  // another image, or already done keeps what it holds, and the record is dropped and listed in
  // PutReport::stale (`inserted` counts the stored ones).
  StatusOr<PutReport> CommitLeased(const std::vector<AuditRecord>& audits);
  // Like CommitAudits, with a conflict policy (import and merge use kPreferValidThenNewer).
  // Every write checks each record with ValidateAuditRecord first.
  StatusOr<PutReport> PutAudits(const std::vector<AuditRecord>& audits, ConflictPolicy policy);

  // The audit of `key`; NOT_FOUND when the key is unknown or not audited yet. An instance key
  // gives the instance's chosen audit (storage/reaudit.h), whose audit_key may be a view key
  // ("X#v2"); a view key gives that view's audit.
  StatusOr<AuditRecord> GetAudit(std::string_view key) const;
  // Every audited view of the instance of `key` (an instance or a view key), by view rank;
  // *chosen (optional) receives the index of the chosen one. NOT_FOUND when none is audited.
  StatusOr<std::vector<AuditRecord>> AuditsOfInstance(std::string_view key,
                                                      size_t* chosen = nullptr) const;
  // The audits of many keys (any shards), grouped per shard internally.
  StatusOr<BatchGetResult> BatchGet(const std::vector<std::string>& keys) const;
  // One page of audits in ascending key order after `page_token` ("" = from the start).
  // page_size in [1, 10000]; INVALID_ARGUMENT for a bad page size or token. A token stays valid
  // across writes: the next page starts after the last key returned.
  StatusOr<ListPage> List(const ListFilter& filter, std::string_view page_token,
                          int page_size) const;
  // Every audit of a sample / a scene (the trainer's lookups), in key order.
  StatusOr<std::vector<AuditRecord>> AuditsOfSample(std::string_view sample_token) const;
  StatusOr<std::vector<AuditRecord>> AuditsOfScene(std::string_view scene_token) const;
  // Calls fn for every audit matching `filter` in key order, one page at a time (memory does
  // not grow with the bank); stops at and returns the first non-OK status fn returns. A record
  // that does not decode goes to `unreadable` when given (and the scan goes on); without it,
  // the scan stops with its DATA_LOSS, which names the key.
  Status ForEachAudit(
      const ListFilter& filter, const std::function<Status(const AuditRecord&)>& fn,
      const std::function<Status(const UnreadableRecord&)>& unreadable = nullptr) const;
  // Number of stored audits (every view's).
  StatusOr<int64_t> CountAudits() const;

  // ---- salvage (bank_salvage.cc; `visa merge --salvage`)

  // Every audit (every view's) of every usable shard that can still be read, shard by shard in
  // row order (not key order), read in ranges of row ids: a range SQLite refuses (DATA_LOSS: a
  // damaged page) is split until the refused rows are isolated, and the rest of the shard is
  // read on. A record that does not decode goes to `unreadable`; what a shard lost goes to
  // `lost` once, after its last record. Stops at the first non-OK status a callback returns,
  // or at an error that is not damage.
  Status SalvageAudits(const std::function<Status(const AuditRecord&)>& fn,
                       const std::function<Status(const UnreadableRecord&)>& unreadable,
                       const std::function<Status(const LostRows&)>& lost) const;
  // CountAudits for a bank that may hold damaged pages: a shard whose table cannot be counted
  // is counted by its index of states, or as 0 when that fails too (a progress total).
  StatusOr<int64_t> CountAuditsSalvaging() const;

  // ---- re-audits

  // Sets the re-audit policy this Bank applies in every later write transaction (a commit or
  // failure of a view releases the instance's next held view when the policy says so), and
  // reconciles the whole bank with it at once: releases the next held view of every instance
  // that qualifies and holds again the pending views k >= 1 it would not have released, so a
  // resume or a changed policy ends as one uninterrupted run would. Audits already made are
  // kept. INVALID_ARGUMENT for a bad policy; FAILED_PRECONDITION when read-only.
  Status SetReauditPolicy(const ReauditPolicy& policy);
  ReauditPolicy reaudit_policy() const;

  // The paper's diagnostics (storage/bank_stats.h), computed over the whole bank.
  StatusOr<BankStats> Stats() const;

  // ---- runs

  // Records a run in every shard; returns its id (info.run_id, or a new unique one).
  StatusOr<std::string> BeginRun(const RunInfo& info);
  // Sets the end time (now) and the counts of a run; NOT_FOUND for an unknown id.
  Status EndRun(std::string_view run_id, int64_t enqueued, int64_t committed, int64_t failed);
  // Every run, oldest first.
  StatusOr<std::vector<RunInfo>> Runs() const;
  // Adds runs (merge): a run id already present is left as it is.
  Status PutRuns(const std::vector<RunInfo>& runs);

  // ---- maintenance

  // PRAGMA integrity_check on every shard: OK, or DATA_LOSS naming the shard and problem.
  Status CheckIntegrity() const;
  // integrity_check (quick = quick_check, which skips index-content checks) of shard i.
  Status CheckShardIntegrity(uint32_t i, bool quick) const;
  // Checkpoints the write-ahead logs into the shard files and truncates them (the files then
  // hold everything; used before measuring or copying a bank).
  Status Checkpoint();
  // Total bytes of the shard files (and their logs) on disk.
  StatusOr<int64_t> DiskBytes() const;

  class Impl;

 private:
  explicit Bank(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

// What every write of an audit checks (CommitAudits, CommitLeased, PutAudits, MarkFailed):
// the record's fields are well formed and within core/record_limits.h, so that every reader
// can read it back. INVALID_ARGUMENT naming `where` and the field.
Status ValidateAuditRecord(const AuditRecord& r, const std::string& where);

// What import and merge check of a record from outside: ValidateAuditRecord, and its keys
// (crop.audit_key, crop.instance_key) well formed (core/record_limits.h ValidateAuditKey: no
// newline, NUL or other character a key never holds).
Status ValidateImportedRecord(const AuditRecord& r, const std::string& where);

// Whether `dir` holds at least one shard file.
bool BankExists(const std::string& dir);

}  // namespace visa::storage

#endif  // VISA_STORAGE_BANK_H_

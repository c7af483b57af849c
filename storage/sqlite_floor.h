// What SQLite itself does on this machine with the bank's work, the bank taken away, so that
// bench/bank_bench can print it beside the bank's own figure and a target the machine cannot
// reach shows as such rather than as a bank to be tuned:
//   - insert: the same rows (the columns Bank::CommitAudits writes for the same records,
//     packed by the same codec), shard files, connection settings, transaction size and writer
//     threads, as plain INSERTs into a bare table (or one with the bank's indexes);
//   - point lookup: the bank's own SELECT of a record by key on the bank's shard files, in one
//     read transaction per shard, each column's bytes touched but nothing decoded or copied.
//
//   InsertFloorOptions o;
//   o.shards = 4;
//   o.batch = 1000;
//   o.indexes = FloorIndexes::kNone;
//   StatusOr<FloorTiming> f = MeasureInsertFloor("/tmp/floor", records, o);
//   double per_s = records.size() / f->wall_seconds;
//   StatusOr<FloorTiming> l = MeasureLookupFloor(bank_dir, 4, keys);
//
// Not part of the bank (its own target, visa::storage_floor, linked by benchmarks only).
// Errors: SQLite's, as Status. MeasureInsertFloor writes (and first removes) shard files under
// `dir` and leaves them for the caller to remove; MeasureLookupFloor only reads. Thread safety:
// one call at a time per directory.
#ifndef VISA_STORAGE_SQLITE_FLOOR_H_
#define VISA_STORAGE_SQLITE_FLOOR_H_

#include <cstdint>
#include <string>
#include <vector>

#include "core/records.h"
#include "core/status.h"

namespace visa::storage {

enum class FloorIndexes {
  kNone,  // a rowid table and nothing else: the least SQLite can write for these rows
  kBank,  // plus the bank's indexes (unique key, state, scene, sample), still no upsert
};

struct InsertFloorOptions {
  uint32_t shards = 4;   // rows go to shard ShardOf(key) as in the bank
  int64_t batch = 1000;  // records per round; each shard's share is one transaction
  FloorIndexes indexes = FloorIndexes::kNone;
};

struct FloorTiming {
  double wall_seconds = 0;  // the timed part only (not opening, creating or closing files)
  double cpu_seconds = 0;   // this process's CPU over the same part
};

StatusOr<FloorTiming> MeasureInsertFloor(const std::string& dir,
                                         const std::vector<AuditRecord>& records,
                                         const InsertFloorOptions& options);

// One lookup of each of `keys`, in order, on the bank of `shards` shards in `bank_dir` (keys
// routed by ShardOf). NOT_FOUND naming the key when one has no audit.
StatusOr<FloorTiming> MeasureLookupFloor(const std::string& bank_dir, uint32_t shards,
                                         const std::vector<std::string>& keys);

}  // namespace visa::storage

#endif  // VISA_STORAGE_SQLITE_FLOOR_H_

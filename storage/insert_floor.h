// What SQLite itself does on this machine with the bank's batched insert, the bank taken away:
// the same rows (the columns Bank::CommitAudits writes for the same records, packed by the same
// codec), the same shard files, connection settings, transaction size and writer threads, but
// plain INSERTs into a bare table. bench/bank_bench prints it beside the bank's own figure, so
// that a target the machine cannot reach shows as such rather than as a bank to be tuned.
//
//   InsertFloorOptions o;
//   o.shards = 4;
//   o.batch = 1000;
//   o.indexes = FloorIndexes::kNone;
//   StatusOr<InsertFloor> f = MeasureInsertFloor("/tmp/floor", records, o);
//   double per_s = records.size() / f->wall_seconds;
//
// Not part of the bank (its own target, visa::storage_floor, linked by benchmarks only).
// Errors: SQLite's, as Status. Writes (and first removes) shard files under `dir`; leaves them
// for the caller to remove. Thread safety: one call at a time per directory.
#ifndef VISA_STORAGE_INSERT_FLOOR_H_
#define VISA_STORAGE_INSERT_FLOOR_H_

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

struct InsertFloor {
  double wall_seconds = 0;  // the insert rounds only (not creating or closing the files)
  double cpu_seconds = 0;   // this process's CPU over the same rounds
};

StatusOr<InsertFloor> MeasureInsertFloor(const std::string& dir,
                                         const std::vector<AuditRecord>& records,
                                         const InsertFloorOptions& options);

}  // namespace visa::storage

#endif  // VISA_STORAGE_INSERT_FLOOR_H_

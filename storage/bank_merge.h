// Merging audit banks: several banks (independent runs, possibly with other shard counts, e.g.
// the `--shard i/N` runs of a cluster) into one bank of M shards.
//
//   auto out = Bank::Open("merged/", {.create_shards = 16});
//   StatusOr<MergeReport> r = MergeBanks({"run-a/", "run-b/"}, **out, {});
//
// Every input is opened read-only and streamed in key order. A key present more than once keeps
// the valid (or repaired) audit over an invalid one over a failed one, then the one completed
// later; on a full tie the record already in the output stays (so earlier inputs win ties).
// The runs of every input are copied. Crops still queued in an input (not audited) are not
// copied: finish them there, or enqueue them again in the merged bank. Merging is idempotent:
// rerunning after an interruption (or with the same inputs) gives the same bank.
//
// Errors: an input that is not a bank, or (without salvage) has a damaged shard (NOT_FOUND /
// FAILED_PRECONDITION, naming it) or a record that does not decode (DATA_LOSS) or that the
// output refuses (INVALID_ARGUMENT), each naming the key and --salvage; an input that is the
// output (INVALID_ARGUMENT), or any write error of the output. The options' `job`
// (core/job_control.h) is told the audits merged after every committed batch, and a stop
// request ends the merge at that batch boundary with CANCELLED; what was committed stays.
//
// Thread safety: as the output Bank.
#ifndef VISA_STORAGE_BANK_MERGE_H_
#define VISA_STORAGE_BANK_MERGE_H_

#include <cstdint>
#include <string>
#include <vector>

#include "core/job_control.h"
#include "storage/bank.h"

namespace visa::storage {

struct MergeSourceReport {
  std::string dir;
  uint32_t shards = 0;
  int64_t read = 0;           // audits read from this input
  int64_t inserted = 0;       // new keys in the output
  int64_t replaced = 0;       // won over an audit already in the output
  int64_t kept_existing = 0;  // lost to an audit already in the output
  int64_t runs = 0;
  std::vector<std::string> skipped_shards;  // with salvage: why each left-out shard was
  // With salvage: the shards read by their file names alone (identity unreadable), one message
  // each.
  std::vector<std::string> unverified_shards;
  // With salvage: the records left out, one message each naming the key: a record that does
  // not decode, or one the output refuses (ValidateAuditRecord: e.g. over the limits of
  // core/record_limits.h, written by an older version).
  std::vector<std::string> left_out_records;
  // With salvage: audits on pages SQLite refuses (a damaged page), read around row by row:
  // how many, and one message per damaged shard naming it, the count and the keys it knows.
  int64_t lost_audits = 0;
  std::vector<std::string> lost_rows;
};

struct MergeReport {
  std::vector<MergeSourceReport> sources;
  int64_t total_read() const;
};

struct MergeOptions {
  int batch_size = 2000;
  JobControl* job = nullptr;  // audits merged, after every committed batch (Set); a stop
                              // between batches. Not owned; nullptr: none.
  // Open the inputs with BankOptions::salvage: a missing, empty, foreign or corrupt shard of
  // an input is left out (and reported) instead of stopping the merge. The way to save the
  // rest of a bank that lost a shard. Records that do not decode or that the output refuses
  // are left out too (MergeSourceReport::left_out_records). Every shard is read with
  // Bank::SalvageAudits, so a damaged page loses only the audits on it (lost_audits).
  bool salvage = false;
};

// What a shard lost to a salvage read, in one line: "<shard>: 3 audits on pages SQLite refuses
// (database disk image is malformed): 'k1', 'k2', 'k3'" (at most 20 keys named).
std::string LostRowsMessage(const LostRows& l);

// The number of audits in each input (for a progress total); opens them read-only.
StatusOr<int64_t> CountAuditsIn(const std::vector<std::string>& inputs, bool salvage = false);

StatusOr<MergeReport> MergeBanks(const std::vector<std::string>& inputs, Bank& out,
                                 const MergeOptions& options);

}  // namespace visa::storage

#endif  // VISA_STORAGE_BANK_MERGE_H_

// What `visa check` verifies of a bank, as a library call: every shard is there, belongs to
// this bank and passes SQLite's integrity check; every audit record decodes and holds the
// bank's limits (ValidateAuditRecord). Records are read as a salvage reads them (row ranges),
// so a damaged page costs only its own rows: every other record is still decoded, and what the
// page held is counted. Never writes.
//
// Thread safety: as the Bank's reads (any thread). Errors: kCancelled when the options' job
// asked to stop; otherwise problems are findings in the report, not errors.
#ifndef VISA_STORAGE_BANK_CHECK_H_
#define VISA_STORAGE_BANK_CHECK_H_

#include <cstdint>
#include <string>
#include <vector>

#include "core/job_control.h"
#include "core/status.h"
#include "storage/bank.h"

namespace visa::storage {

struct BankCheckOptions {
  bool quick = false;                // quick_check: skips matching indexes to their tables
  int64_t max_record_problems = 20;  // records named one by one; the rest are counted
  // Told the shards checked; its stop request is polled between shards and between records.
  // Not owned; nullptr: nobody watches, nothing stops.
  JobControl* job = nullptr;
};

struct BankCheckReport {
  uint32_t shards = 0;
  size_t bad_shards = 0;    // shards missing, foreign, of unreadable identity or failing the
                            // integrity check
  int64_t records = 0;      // records that decode and hold the limits
  int64_t bad_records = 0;  // records that do not (undecodable or past a limit)
  int64_t lost = 0;         // audits on pages SQLite refuses to read
  // Shards first, then up to max_record_problems records, then each damaged range; each
  // names the shard or the key.
  std::vector<std::string> problems;
  // Whether bank-manifest.json is there. A bank made before manifests has none (not a problem:
  // its shards were judged by agreeing with each other) until a writable open writes it.
  bool manifest = true;
  std::string manifest_path;  // <bank>/bank-manifest.json
  bool sound() const { return problems.empty(); }
};

// Opens nothing: `bank` is opened read-only with salvage on by the caller, so that every
// shard it could not open is already in unusable_shards().
StatusOr<BankCheckReport> CheckBank(const Bank& bank, const BankCheckOptions& options);

}  // namespace visa::storage

#endif  // VISA_STORAGE_BANK_CHECK_H_

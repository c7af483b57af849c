// Streaming JSONL export and import of audit records (core/record_json.h), one line per audit,
// in ascending key order. Memory stays flat however large the bank or the file: export reads
// the bank a page at a time, import commits in batches.
//
//   std::ofstream out("audits.jsonl");
//   StatusOr<int64_t> n = ExportJsonl(bank, out, {});
//   std::ifstream in("audits.jsonl");
//   StatusOr<ImportReport> r = ImportJsonl(bank, in, {.source = "audits.jsonl"});
//
// Round trip: exporting, importing into an empty bank and exporting again gives the same bytes.
// Import resolves a key already in the bank like a merge (ConflictPolicy::
// kPreferValidThenNewer), so importing the same file twice changes nothing.
//
// Errors: a bad line (not a record, or one the bank would refuse: ValidateImportedRecord, the
// limits of core/record_limits.h and ranges of core/audit_ranges.h) stops the import with
// INVALID_ARGUMENT
// "<source>:<line>: <field>: why";
// the batches before it stay committed (rerunning after the fix is safe). Stream failures are
// INTERNAL naming the source. Progress and stop requests go through the options' `job`
// (core/job_control.h; nullptr: none): export reports the records written every 500 records
// and at its end, and stops between records (CANCELLED "export interrupted"); import reports
// the lines read after every committed batch and stops at a batch boundary (CANCELLED naming
// the line); what was committed stays.
//
// Thread safety: as the Bank; one call uses the streams it is given from one thread.
#ifndef VISA_STORAGE_BANK_JSONL_H_
#define VISA_STORAGE_BANK_JSONL_H_

#include <cstdint>
#include <istream>
#include <ostream>
#include <string>

#include "core/job_control.h"
#include "storage/bank.h"

namespace visa::storage {

struct ExportOptions {
  ListFilter filter;
  JobControl* job = nullptr;  // records written (Set); a stop between records. Not owned.
};

// Writes the audits matching options.filter; returns how many.
StatusOr<int64_t> ExportJsonl(const Bank& bank, std::ostream& out, const ExportOptions& options);

struct ImportOptions {
  std::string source = "input";  // named in errors
  int batch_size = 2000;
  JobControl* job = nullptr;  // lines read, after every committed batch (Set); a stop between
                              // batches. Not owned.
  // A key whose stored crop has another image hash than the record's: false refuses the
  // record (ALREADY_EXISTS naming the key; the batch is not written), true takes the record's
  // crop and audit (by the usual conflict rule).
  bool replace_images = false;
};

struct ImportReport {
  int64_t lines = 0;  // records read (blank lines are skipped and not counted)
  PutReport put;
};

StatusOr<ImportReport> ImportJsonl(Bank& bank, std::istream& in, const ImportOptions& options);

}  // namespace visa::storage

#endif  // VISA_STORAGE_BANK_JSONL_H_

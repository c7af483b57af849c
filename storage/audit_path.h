// What a path given as an audit source is, so that opening the wrong kind of path fails with
// what it is and what to open instead (a bank directory given as an export, a crop manifest
// given as audits, one shard file given as a bank), rather than as an empty source whose every
// key is missing.
//
//   Status s = CheckAuditPath(path, AuditPathKind::kAuditExport);  // before indexing an export
//
// Errors: NOT_FOUND when nothing is at the path; INVALID_ARGUMENT naming what the path is and
// what to use. Thread safety: reads the file system only.
#ifndef VISA_STORAGE_AUDIT_PATH_H_
#define VISA_STORAGE_AUDIT_PATH_H_

#include <string>

#include "core/status.h"

namespace visa::storage {

enum class AuditPathKind {
  kMissing,
  kBankDirectory,  // holds shard-*-of-*.sqlite files
  kCropDirectory,  // holds a manifest.jsonl (crops from `visa extract`)
  kOtherDirectory,
  kShardFile,     // an SQLite file (one shard of a bank)
  kCropManifest,  // JSONL whose first record is a crop record
  kAuditExport,   // JSONL whose first record is an audit record (or an empty file)
  kOtherFile,
};

AuditPathKind ClassifyAuditPath(const std::string& path);

// OK when `path` is of kind `want` (kAuditExport or kBankDirectory); else the error above.
Status CheckAuditPath(const std::string& path, AuditPathKind want);

}  // namespace visa::storage

#endif  // VISA_STORAGE_AUDIT_PATH_H_

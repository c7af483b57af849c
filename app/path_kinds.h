// What a path flag names when it is the wrong kind of path, and the command that fits: an
// export, a crop directory or manifest, a bank, a shard file or nothing, told apart by
// storage/audit_path.h (the same test the Python side runs), for every flag that takes a path.
//
//   if (std::string why = WrongKindOfPath("--manifest", manifest, PathUse::kCropManifest);
//       !why.empty()) { std::cerr << "visa submit: " << why << "\n"; return 1; }
//
// The message begins with the flag and the path: "--manifest a.jsonl: an audit export (JSONL of
// audit records), not a crop manifest: ...". Thread safety: reads the file system only.
#ifndef VISA_APP_PATH_KINDS_H_
#define VISA_APP_PATH_KINDS_H_

#include <string>

namespace visa::app {

enum class PathUse {
  kBank,           // a bank to read (stats, get, gallery, export, check, merge's inputs, compare)
  kBankToWrite,    // a bank, or where to create one (audit, serve, import, merge --out)
  kAuditExport,    // a JSONL export to read (import --in)
  kCropManifest,   // a crop manifest to read (audit and submit --manifest)
  kCropDirectory,  // the directory of a crop manifest, for its images (gallery/compare --crops)
  kFileToWrite,    // a file to write (export --out)
  kCropsToWrite,   // a crop directory to write or resume (extract --out)
  kPageToWrite,    // a directory for a page (gallery --out, compare --gallery)
};

// "" when `path` suits `use` (or is a kind the reader's own error describes: a file that is not
// JSON, a directory that is not a bank); else the message above.
std::string WrongKindOfPath(const std::string& flag, const std::string& path, PathUse use);

}  // namespace visa::app

#endif  // VISA_APP_PATH_KINDS_H_

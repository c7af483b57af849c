// The one reader of crop manifests (JSONL of CropRecord, core/record_json.h): `visa extract`
// resumes from it, `visa audit` enqueues from it, `visa submit` sends from it. The rule
// (docs/service.md, "Crop manifests"):
//   - blank lines are skipped;
//   - every other line is one crop record whose image_path is relative and stays under the
//     manifest's directory (core/relative_path.h); a line that is not is a bad line;
//   - the LAST line, when it does not parse, is a write cut short (`visa extract` stopped
//     mid-line): it is dropped, not an error, and reported as torn (ManifestEnd);
//   - a line over kMaxManifestLineBytes is a bad line, unread past the limit (bounded memory).
// A bad line is an error naming path:line, what is wrong and what to do (DATA_LOSS); the
// streaming form hands it to the caller, which reports it and goes on (audit, submit) or stops.
//
//   ManifestEnd end;
//   Status s = ReadManifest(path, [&](CropRecord r, int64_t line) { ...; return Status::Ok(); },
//                           [&](const Status& bad) { report(bad); return Status::Ok(); }, &end);
//
// Thread safety: none needed (no shared state).
#ifndef VISA_EXTRACT_MANIFEST_H_
#define VISA_EXTRACT_MANIFEST_H_

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "core/records.h"
#include "core/status.h"

namespace visa::extract {

// A crop record's JSON line is well under 4 KiB; a longer line is not one.
inline constexpr size_t kMaxManifestLineBytes = 1 << 20;

// How a manifest read ended.
struct ManifestEnd {
  size_t valid_bytes = 0;  // length of the prefix up to the end of the last good line
  int64_t lines = 0;       // lines read (the torn one included)
  int64_t torn_line = 0;   // the dropped torn last line's number, 0 when none
  std::string torn;        // the warning to show for it ("" when none): names path:line
};

// Streams the manifest: `each` gets every good record with its line number, `bad` every bad
// line's error (DATA_LOSS "path:line: what; what to do"); a non-OK status from either stops the
// read and is returned. NOT_FOUND when the file does not exist; INTERNAL when it cannot be read.
Status ReadManifest(const std::string& path,
                    const std::function<Status(CropRecord record, int64_t line)>& each,
                    const std::function<Status(const Status& bad_line)>& bad,
                    ManifestEnd* end = nullptr);

// How many lines of the manifest are not blank, without parsing them: at most one more than
// the records and bad lines ReadManifest gives (a torn last line counts here), for a progress
// bar's total before the read. Reads in fixed-size chunks (bounded memory, any line length).
// NOT_FOUND when the file does not exist; INTERNAL when it cannot be read.
StatusOr<int64_t> CountManifestLines(const std::string& path);

// The whole manifest in memory, for resuming an extraction and for tests: a missing file is an
// empty manifest (none written yet), a bad line is its error; `*valid_bytes` (if given) is the
// length of the good prefix.
StatusOr<std::vector<CropRecord>> ReadManifest(const std::string& path,
                                               size_t* valid_bytes = nullptr);

}  // namespace visa::extract

#endif  // VISA_EXTRACT_MANIFEST_H_

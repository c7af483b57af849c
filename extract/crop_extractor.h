// Writes the planned crops (nuscenes/selection.h) as JPEG files and a manifest: one
// CropRecord JSON line per crop (core/record_json.h), in <out>/manifest.jsonl, with image files
// <out>/crops/<audit key>.jpg ('/' and the '#' of a view key become '_': "<token>_v1.jpg").
// image_hash = Hex64(Fnv1a64(bytes of the JPEG file)).
//
// Each source image is decoded once: the crops are grouped by image and the groups are spread
// over `threads` threads. Resumable: crops already in the manifest whose file exists are
// skipped; a torn last manifest line (a crash mid-write) is dropped; a crop file is written to
// a temporary name and renamed before its manifest line is appended, so the manifest never
// names a missing or partial file.
//
//   ExtractOptions o{.out = dir};
//   StatusOr<ExtractStats> s = ExtractCrops(dataset, plan, o, &progress);
//
// `job` (core/job_control.h; nullptr: none, not owned) is told the plan's size and the crops
// done (skipped ones included), from the worker threads; its stop request is polled between
// source images, and a stop ends the run there with `interrupted` set (the manifest stays
// consistent, a rerun resumes).
// A source image that is missing, not a regular file, over 64 MiB, whose header says another
// size than its sample_data (checked before decoding), or that does not decode is not an
// error: its view is skipped (its crops are not written) with a warning in the stats, and the
// run goes on; a rerun tries it again. Errors: DATA_LOSS naming a corrupt manifest line before
// the last; INTERNAL naming a file that cannot be written. Work finished before an error stays
// recorded.
// Thread safety: one call at a time per output directory.
#ifndef VISA_EXTRACT_CROP_EXTRACTOR_H_
#define VISA_EXTRACT_CROP_EXTRACTOR_H_

#include <cstdint>
#include <string>
#include <vector>

#include "core/job_control.h"
#include "core/status.h"
#include "extract/manifest.h"  // ReadManifest: the one manifest reader
#include "nuscenes/dataset.h"
#include "nuscenes/selection.h"

namespace visa::extract {

struct ExtractOptions {
  std::string out;
  int threads = 2;
  int jpeg_quality = 90;
  // A crop with more pixels than this is resized (same aspect ratio, core/pixel_budget.h)
  // before it is encoded; crop_width / crop_height are then the resized size. 0 = off.
  int64_t max_crop_pixels = 0;
};

struct ExtractStats {
  int64_t planned = 0;                // crops in the plan
  int64_t skipped = 0;                // already written by an earlier run
  int64_t written = 0;                // written now
  int64_t images = 0;                 // source images decoded now
  int64_t skipped_views = 0;          // source images skipped (missing or bad), with their crops
  int64_t skipped_view_crops = 0;     // planned crops of those views, not written
  std::vector<std::string> warnings;  // one per skipped view: the file and why
  bool interrupted = false;           // the job asked to stop before the last image
};

// The crop file name of an audit key, relative to the output directory.
std::string CropPath(const std::string& audit_key);

StatusOr<ExtractStats> ExtractCrops(const nuscenes::Dataset& ds,
                                    const std::vector<nuscenes::PlannedCrop>& plan,
                                    const ExtractOptions& o, JobControl* job);

}  // namespace visa::extract

#endif  // VISA_EXTRACT_CROP_EXTRACTOR_H_

// Crop images for the galleries, read from the directory of a crop manifest: a record's
// crop.image_path is relative to it (what `visa extract` writes). Banks drop images when an
// audit is committed, so this is where a gallery's pictures come from.
//
//   CropFiles files("crops/");
//   CropLoader loader = files.Loader();
//   ... WriteGallery(records, loader, out, o) ...
//   if (!files.first_missing().empty()) ...   // the first image looked for and not found
//
// The loader returns INVALID_ARGUMENT for an empty path or one that leaves the directory (a
// path from a bank never reads outside it), NOT_FOUND for a missing file, and the read error of
// a file that is not a regular file or is over kMaxCropFileBytes (fileio/regular_file.h).
// Thread safety: not thread safe (the loader records the first missing file); the CropFiles
// must outlive its loader.
#ifndef VISA_REPORT_CROP_FILES_H_
#define VISA_REPORT_CROP_FILES_H_

#include <cstdint>
#include <filesystem>
#include <string>

#include "report/gallery.h"

namespace visa::report {

inline constexpr int64_t kMaxCropFileBytes = 64 << 20;

class CropFiles {
 public:
  explicit CropFiles(const std::string& dir);
  CropLoader Loader();
  // The first crop file looked for and not found ("" when none).
  const std::string& first_missing() const { return first_missing_; }

 private:
  std::filesystem::path root_;
  std::string first_missing_;
};

}  // namespace visa::report

#endif  // VISA_REPORT_CROP_FILES_H_

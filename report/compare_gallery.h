// The gallery of `visa compare --gallery DIR`: the crops where two teachers disagree, each as a
// row with the crop, the annotation class, and the two teachers' verdicts side by side (class,
// confidence, reliability, status, reason), plus the `visa get` command of each bank. It
// writes, into one directory that opens from the file system with no server:
//   index.html        the teachers, the class agreement (overall and by annotation class), the
//                     disagreements (the listed ones of the comparison)
//   crops/NNNNN.jpg   one thumbnail per crop whose image the loader gives
//
//   StatusOr<CompareGallerySummary> s = WriteCompareGallery(cmp, &loader, "out/", {});
//
// Banks drop crop images when an audit is committed, so images come from the crop manifest's
// directory (the loader); with no loader every row says "no image" and the page says why.
// Errors: INVALID_ARGUMENT for a thumbnail side outside [48, 512]; UNAVAILABLE when out_dir or
// a file in it cannot be written; a crop the loader cannot give is not an error (counted in
// missing_images). Thread safety: a function of its arguments; the loader is called from the
// calling thread.
#ifndef VISA_REPORT_COMPARE_GALLERY_H_
#define VISA_REPORT_COMPARE_GALLERY_H_

#include <string>
#include <vector>

#include "core/status.h"
#include "report/compare.h"
#include "report/gallery.h"

namespace visa::report {

struct CompareGalleryOptions {
  int thumb = 128;  // thumbnail side, pixels
};

struct CompareGallerySummary {
  int shown = 0;                   // disagreements drawn (the comparison's listed ones)
  int missing_images = 0;          // of those, crops without an image
  std::vector<std::string> files;  // every file written, relative to out_dir
};

// `loader` may be null: no images available.
StatusOr<CompareGallerySummary> WriteCompareGallery(const TeacherComparison& c,
                                                    const CropLoader* loader,
                                                    const std::string& out_dir,
                                                    const CompareGalleryOptions& options);

}  // namespace visa::report

#endif  // VISA_REPORT_COMPARE_GALLERY_H_

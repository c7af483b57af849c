// `visa gallery`: a static HTML page to look at what the teacher said. It writes, into one
// directory that opens from the file system with no server:
//   index.html        the summary, the plots, and the contact sheets with a tooltip per crop
//   sheet_NNN.png     contact sheets of crops, each labelled with the teacher's class,
//                     confidence, reliability, the annotation class and whether they agree
//   confusion.png     teacher class (columns, plus "invalid") vs annotation class (rows)
//   reliability.png   agreement and count per reliability bin [0,.2) .. [.8,1]
//
//   GalleryOptions o;  o.disagree_only = true;
//   StatusOr<GallerySummary> s = WriteGallery(records, loader, "out/gallery", o);
//
// The plots use every record given; the sheets only those the filters keep (at most
// max_crops). Errors: INVALID_ARGUMENT for bad options, the loader's error for a crop that
// cannot be read is not fatal (the cell says "no image"), an unwritable out_dir is returned.
// Thread safety: a function of its arguments; the loader is called from the calling thread.
#ifndef VISA_CLIENT_GALLERY_GALLERY_H_
#define VISA_CLIENT_GALLERY_GALLERY_H_

#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "core/records.h"
#include "core/status.h"

namespace visa::gallery {

struct GalleryOptions {
  std::optional<ObjectClass> cls;     // keep audits whose teacher or annotation class is this
  std::optional<AuditStatus> status;  // keep audits with this status
  bool disagree_only = false;         // keep audits whose teacher class differs from the label
  int max_crops = 480;                // crops shown in the sheets, in the order given
  int thumb = 128;                    // thumbnail side, pixels
  int columns = 8;                    // cells per sheet row
  int rows_per_sheet = 6;
};

struct GallerySummary {
  int records = 0;  // records given
  int kept = 0;     // records the filters keep
  int shown = 0;    // crops drawn in the sheets
  int sheets = 0;
  int missing_images = 0;
  std::vector<std::string> files;  // every file written, relative to out_dir
};

// Whether the teacher's class equals the annotation class; nullopt when either is unknown.
std::optional<bool> Agrees(const AuditRecord& r);
bool Keeps(const AuditRecord& r, const GalleryOptions& o);

// Returns the JPEG (or PNG) bytes of a record's crop.
using CropLoader = std::function<StatusOr<std::string>(const AuditRecord&)>;

StatusOr<GallerySummary> WriteGallery(const std::vector<AuditRecord>& records,
                                      const CropLoader& loader, const std::string& out_dir,
                                      const GalleryOptions& options);

}  // namespace visa::gallery

#endif  // VISA_CLIENT_GALLERY_GALLERY_H_

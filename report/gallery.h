// `visa gallery`: a static HTML page to look at what the teacher said. It writes, into one
// directory that opens from the file system with no server:
//   index.html        a summary line, a legend, then the crops in sections, each with its
//                     count: disagreements (teacher class != annotation class, with the
//                     teacher's reason), invalid audits (with the error), agreements, and audits
//                     that cannot be compared; then the plots
//   crops/NNNNN.jpg   one thumbnail per crop shown; under it, as text: "T class c conf r rel"
//                     (the teacher), "A class · status" (the annotation), the audit key and the
//                     `visa get KEY ...` command that prints the whole audit
//   confusion.png     teacher class (columns, plus "invalid") vs annotation class (rows)
//   reliability.png   top-1 agreement and count per reliability bin [0,.2) .. [.8,1]: the cells
//                     of `visa stats` (storage::AccumulateAudit, ReliabilityBin), so an audit
//                     with a reliability but no class counts there as a disagreement
//
//   GalleryOptions o;  o.disagree_only = true;  o.get_command = "--bank bank/";
//   StatusOr<GallerySummary> s = WriteGallery(
//       [&bank](const auto& fn) { return bank.ForEachAudit({}, fn); }, loader, "out/gallery", o);
//
// The records are read in one pass (a scan, e.g. a bank's ForEachAudit a page at a time): memory
// holds the plots' counts and at most max_crops records per section, not the records. The plots
// use every record; the sections only those the filters keep (at most max_crops, taken section
// by section in the order above). Errors: a scan's error is returned; INVALID_ARGUMENT for bad
// options, the loader's error for a crop that cannot be read is not fatal (the cell says "no
// image"), an unwritable out_dir is returned.
// Thread safety: a function of its arguments; the loader is called from the calling thread.
#ifndef VISA_REPORT_GALLERY_H_
#define VISA_REPORT_GALLERY_H_

#include <array>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "core/bank_stats.h"
#include "core/records.h"
#include "core/status.h"

namespace visa::report {

struct GalleryOptions {
  std::optional<ObjectClass> cls;     // keep audits whose teacher or annotation class is this
  std::optional<AuditStatus> status;  // keep audits with this status
  bool disagree_only = false;         // keep audits whose teacher class differs from the label
  int max_crops = 480;                // crops shown, disagreements and invalid audits first
  int thumb = 128;                    // thumbnail side, pixels
  // What follows `visa get KEY` in each crop's command: where the audit is ("--bank bank/").
  std::string get_command;
};

struct GallerySummary {
  int records = 0;  // records given
  int kept = 0;     // records the filters keep
  int shown = 0;    // crops drawn in the sheets
  int sheets = 0;   // sections with crops
  int missing_images = 0;
  std::vector<std::string> files;  // every file written, relative to out_dir
  // What reliability.png plots: BankStats::by_reliability over every record.
  std::array<AgreementCell, kNumReliabilityBins> by_reliability{};
};

// Whether the teacher's class equals the annotation class; nullopt when either is unknown.
std::optional<bool> Agrees(const AuditRecord& r);
bool Keeps(const AuditRecord& r, const GalleryOptions& o);

// Returns the JPEG (or PNG) bytes of a record's crop.
using CropLoader = std::function<StatusOr<std::string>(const AuditRecord&)>;

// Calls fn for every record, in order; returns fn's first error (and stops there) or its own.
using RecordScan = std::function<Status(const std::function<Status(const AuditRecord&)>& fn)>;

StatusOr<GallerySummary> WriteGallery(const RecordScan& scan, const CropLoader& loader,
                                      const std::string& out_dir, const GalleryOptions& options);
// The same over records in memory.
StatusOr<GallerySummary> WriteGallery(const std::vector<AuditRecord>& records,
                                      const CropLoader& loader, const std::string& out_dir,
                                      const GalleryOptions& options);

}  // namespace visa::report

#endif  // VISA_REPORT_GALLERY_H_

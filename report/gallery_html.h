// The pieces the HTML pages of report/ share (the audit gallery, report/gallery.h, and the
// teacher comparison's gallery, report/compare_gallery.h): escaping, numbers and class names as
// a caption shows them, and crop thumbnails written beside the page.
//
//   html << "<td>" << gallery_html::ClassCell(r.audit.cls, "-") << "</td>";
//   StatusOr<std::string> src = gallery_html::WriteCropThumbnail(loader, r, 128, out, &n, &miss);
//
// Errors: WriteIndexHtml and WriteCropThumbnail return UNAVAILABLE when a file cannot be
// written; WriteCropThumbnail returns INTERNAL when a thumbnail cannot be encoded. A crop the
// loader cannot give (or that does not decode) is not an error: "" is returned and *missing
// counted.
// Thread safety: pure functions, except the two that write a file.
#ifndef VISA_REPORT_GALLERY_HTML_H_
#define VISA_REPORT_GALLERY_HTML_H_

#include <optional>
#include <string>
#include <string_view>

#include "core/records.h"
#include "core/status.h"
#include "report/gallery.h"

namespace visa::report::gallery_html {

// `s` with & < > " ' escaped, for element text and quoted attribute values.
std::string HtmlEscape(std::string_view s);
// `v` with `digits` decimals ("0.83").
std::string Fixed(double v, int digits);
// A class as a caption shows it: the short name of the metrics table, the full name on hover;
// `unknown` (not escaped) when there is none.
std::string ClassCell(const std::optional<ObjectClass>& c, const char* unknown);

// Writes `html` as out_dir/index.html (UNAVAILABLE naming the file when it cannot).
Status WriteIndexHtml(const std::string& out_dir, const std::string& html);

// The crop of `r` (from `loader`) letterboxed into a side x side JPEG written as
// out_dir/crops/NNNNN.jpg, NNNNN = *next_index (then incremented); returns that relative name,
// or "" (and ++*missing) when the loader fails or the bytes do not decode. out_dir/crops must
// exist.
StatusOr<std::string> WriteCropThumbnail(const CropLoader& loader, const AuditRecord& r, int side,
                                         const std::string& out_dir, int* next_index, int* missing);

}  // namespace visa::report::gallery_html

#endif  // VISA_REPORT_GALLERY_HTML_H_

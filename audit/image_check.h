// Whether a crop image decodes completely and cleanly, with the format's own library: libjpeg
// (libjpeg-turbo) for JPEG, libpng for PNG. The caller has read the size from the header
// (core/image_header.h) and refused it over its limits before calling these.
//
//   Status s = CheckJpegDecodes(bytes, /*max_scans=*/100, w, h);
//   Status s = CheckPngDecodes(bytes, w, h);
//
// JPEG: decoded at 1/8 scale in grey, which still reads and entropy-decodes every scan (what
// can fail) but skips most of the inverse DCT and the colour conversion. Every libjpeg warning
// is an error ("Corrupt JPEG data: premature end of data segment", "Premature end of JPEG
// file", "bad Huffman code", ...: libjpeg would otherwise fill the missing data with grey), and
// so is a scan past `max_scans` (each scan of a progressive JPEG walks the whole coefficient
// buffer; libjpeg-turbo's own defence against scan bombs is such a limit). Memory: libjpeg's
// coefficient buffer of a progressive image (2 bytes per pixel and component), freed on return.
// PNG: every row of every pass is inflated and unfiltered into libpng's own row buffer (no
// image buffer), then the chunks up to IEND are read; libpng errors (CRC of a critical chunk,
// truncated data, bad filter) refuse the image, its warnings (ancillary chunks) do not.
// Memory: two rows.
//
// Errors: INVALID_ARGUMENT with what is wrong, without a field name (the caller adds it).
// Thread safety: pure functions (each call has its own decoder).
#ifndef VISA_AUDIT_IMAGE_CHECK_H_
#define VISA_AUDIT_IMAGE_CHECK_H_

#include <cstdint>
#include <string_view>

#include "core/status.h"

namespace visa::audit {

Status CheckJpegDecodes(std::string_view bytes, int64_t max_scans, int64_t width, int64_t height);
Status CheckPngDecodes(std::string_view bytes, int64_t width, int64_t height);

}  // namespace visa::audit

#endif  // VISA_AUDIT_IMAGE_CHECK_H_

#include "audit/limits.h"

#include "audit/image_check.h"
#include "core/image_header.h"

namespace visa::audit {
namespace {

Status Bad(std::string_view field, const std::string& what) {
  return Status::InvalidArgument(std::string(field) + ": " + what);
}

}  // namespace

Status ValidateCropImage(std::string_view bytes, const Limits& limits, std::string_view field,
                         int* width, int* height) {
  if (bytes.empty()) return Bad(field, "empty");
  if (static_cast<int64_t>(bytes.size()) > limits.max_image_bytes) {
    return Bad(field, std::to_string(bytes.size()) + " bytes, the limit is " +
                          std::to_string(limits.max_image_bytes) + " (limits.max_image_bytes)");
  }
  // Refuse a decompression bomb before decoding it: the size is the header's.
  StatusOr<ImageHeader> h = ReadImageHeader(bytes);
  if (!h.ok()) return Bad(field, h.status().message());
  if (h->width > kMaxImageSide || h->height > kMaxImageSide) {
    return Bad(field, std::to_string(h->width) + "x" + std::to_string(h->height) +
                          " pixels: a side over " + std::to_string(kMaxImageSide));
  }
  if (h->width * h->height > limits.max_image_pixels) {
    return Bad(field, std::to_string(h->width) + "x" + std::to_string(h->height) +
                          " pixels, the limit is " + std::to_string(limits.max_image_pixels) +
                          " (limits.max_image_pixels)");
  }
  Status decodes = h->format == ImageFormat::kJpeg
                       ? CheckJpegDecodes(bytes, limits.max_jpeg_scans, h->width, h->height)
                       : CheckPngDecodes(bytes, h->width, h->height);
  if (!decodes.ok()) return Bad(field, decodes.message());
  if (width) *width = static_cast<int>(h->width);
  if (height) *height = static_cast<int>(h->height);
  return Status::Ok();
}

}  // namespace visa::audit

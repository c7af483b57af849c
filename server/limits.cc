#include "server/limits.h"

#include "core/image_header.h"
#include "core/view_key.h"
#include "server/image_check.h"

namespace visa::server {
namespace {

Status Bad(std::string_view field, const std::string& what) {
  return Status::InvalidArgument(std::string(field) + ": " + what);
}

bool KeyChar(char c) {
  return (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == '.' ||
         c == '_' || c == ':' || c == '/' || c == '-';
}

}  // namespace

Status ValidateAuditKey(std::string_view key, std::string_view field) {
  if (key.empty()) return Bad(field, "empty");
  if (key.size() > kMaxAuditKeyLength) {
    return Bad(field, "longer than " + std::to_string(kMaxAuditKeyLength) + " characters (" +
                          std::to_string(key.size()) + ")");
  }
  // A further view's key is its instance's key and "#v<k>" (core/view_key.h).
  const std::string_view base = InstanceKeyOfKey(key);
  if (base.empty()) return Bad(field, "a view suffix without an instance key");
  for (size_t i = 0; i < base.size(); ++i) {
    if (!KeyChar(base[i])) {
      return Bad(field, "character " + std::to_string(i) +
                            " is not one of A-Z a-z 0-9 . _ : / - (keys are instance tokens or "
                            "<scene_token>/<frame_index>/<box_index>, a further view's with "
                            "#v1 .. #v7)");
    }
  }
  return Status::Ok();
}

Status ValidateFieldLength(std::string_view value, size_t max_bytes, std::string_view field) {
  if (value.size() <= max_bytes) return Status::Ok();
  return Bad(field,
             std::to_string(value.size()) + " bytes, the limit is " + std::to_string(max_bytes));
}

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

}  // namespace visa::server

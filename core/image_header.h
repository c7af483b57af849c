// What an encoded crop image is and how large it says it is, read from its first bytes and its
// header alone (no decoding), so that a size can be refused before any pixel is allocated.
//
//   ImageFormat f = ImageFormatOf(bytes);             // kJpeg, kPng or kUnknown (by signature)
//   StatusOr<ImageHeader> h = ReadImageHeader(bytes); // JPEG: first SOFn; PNG: the IHDR chunk
//   std::string url = std::string("data:") + MediaTypeOf(f) + ";base64,...";
//
// Errors: INVALID_ARGUMENT saying what is wrong ("neither a JPEG nor a PNG (by its first
// bytes)", "no image size in the header", "PNG: the first chunk is not IHDR"); the caller adds
// the field. Thread safety: pure functions.
#ifndef VISA_CORE_IMAGE_HEADER_H_
#define VISA_CORE_IMAGE_HEADER_H_

#include <cstdint>
#include <string_view>

#include "core/status.h"

namespace visa {

enum class ImageFormat { kUnknown, kJpeg, kPng };

// By signature: FF D8 FF for JPEG, the 8-byte PNG signature.
ImageFormat ImageFormatOf(std::string_view bytes);

// "image/jpeg", "image/png", "application/octet-stream".
const char* MediaTypeOf(ImageFormat f);
// "JPEG", "PNG", "unknown".
const char* ImageFormatName(ImageFormat f);

struct ImageHeader {
  ImageFormat format = ImageFormat::kUnknown;
  int64_t width = 0, height = 0;  // as the header says (both > 0)
};

StatusOr<ImageHeader> ReadImageHeader(std::string_view bytes);

}  // namespace visa

#endif  // VISA_CORE_IMAGE_HEADER_H_

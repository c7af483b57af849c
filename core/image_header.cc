#include "core/image_header.h"

#include <algorithm>

namespace visa {
namespace {

unsigned Byte(std::string_view b, size_t i) { return static_cast<unsigned char>(b[i]); }

int64_t Be16(std::string_view b, size_t i) { return (int64_t{Byte(b, i)} << 8) | Byte(b, i + 1); }

int64_t Be32(std::string_view b, size_t i) { return (Be16(b, i) << 16) | Be16(b, i + 2); }

constexpr unsigned char kPngSignature[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1A, '\n'};

}  // namespace

ImageFormat ImageFormatOf(std::string_view b) {
  if (b.size() > 3 && Byte(b, 0) == 0xFF && Byte(b, 1) == 0xD8 && Byte(b, 2) == 0xFF) {
    return ImageFormat::kJpeg;
  }
  if (b.size() > 8 &&
      std::equal(kPngSignature, kPngSignature + 8, b.begin(),
                 [](unsigned char a, char c) { return a == static_cast<unsigned char>(c); })) {
    return ImageFormat::kPng;
  }
  return ImageFormat::kUnknown;
}

const char* MediaTypeOf(ImageFormat f) {
  switch (f) {
    case ImageFormat::kJpeg:
      return "image/jpeg";
    case ImageFormat::kPng:
      return "image/png";
    case ImageFormat::kUnknown:
      break;
  }
  return "application/octet-stream";
}

const char* ImageFormatName(ImageFormat f) {
  switch (f) {
    case ImageFormat::kJpeg:
      return "JPEG";
    case ImageFormat::kPng:
      return "PNG";
    case ImageFormat::kUnknown:
      break;
  }
  return "unknown";
}

StatusOr<ImageHeader> ReadImageHeader(std::string_view b) {
  ImageHeader h;
  h.format = ImageFormatOf(b);
  if (h.format == ImageFormat::kUnknown) {
    return Status::InvalidArgument("neither a JPEG nor a PNG (by its first bytes)");
  }
  if (h.format == ImageFormat::kPng) {
    // Signature, then the IHDR chunk: length 13, "IHDR", width, height (big-endian).
    if (b.size() < 33 || Be32(b, 8) != 13 || b.substr(12, 4) != "IHDR") {
      return Status::InvalidArgument("PNG: the first chunk is not a 13-byte IHDR");
    }
    h.width = Be32(b, 16);
    h.height = Be32(b, 20);
    if (h.width > 0x7FFFFFFF || h.height > 0x7FFFFFFF) {
      return Status::InvalidArgument("PNG: a side over 2^31-1 in IHDR");
    }
  } else {
    // Segments from SOI to the first SOFn (C0..CF but DHT C4, JPG C8, DAC CC).
    bool found = false;
    for (size_t i = 2; !found && i + 9 < b.size();) {
      if (Byte(b, i) != 0xFF) break;
      const unsigned m = Byte(b, i + 1);
      if (m == 0xFF) {  // fill byte
        ++i;
        continue;
      }
      if (m >= 0xC0 && m <= 0xCF && m != 0xC4 && m != 0xC8 && m != 0xCC) {
        h.height = Be16(b, i + 5);
        h.width = Be16(b, i + 7);
        found = true;
        break;
      }
      const int64_t len = Be16(b, i + 2);
      if (len < 2) break;
      i += 2 + static_cast<size_t>(len);
    }
    if (!found) return Status::InvalidArgument("JPEG: no frame header (SOFn) with the image size");
  }
  if (h.width <= 0 || h.height <= 0) {
    return Status::InvalidArgument(std::string(ImageFormatName(h.format)) + ": header says " +
                                   std::to_string(h.width) + "x" + std::to_string(h.height));
  }
  return h;
}

}  // namespace visa

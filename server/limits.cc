#include "server/limits.h"

#include <opencv2/imgcodecs.hpp>
#include <vector>

namespace visa::server {
namespace {

Status Bad(std::string_view field, const std::string& what) {
  return Status::InvalidArgument(std::string(field) + ": " + what);
}

bool KeyChar(char c) {
  return (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == '.' ||
         c == '_' || c == ':' || c == '/' || c == '-';
}

// Width and height from a PNG IHDR, or false.
bool PngSize(std::string_view b, int64_t* w, int64_t* h) {
  if (b.size() < 24) return false;
  auto be32 = [&](size_t o) {
    return (int64_t{static_cast<unsigned char>(b[o])} << 24) |
           (int64_t{static_cast<unsigned char>(b[o + 1])} << 16) |
           (int64_t{static_cast<unsigned char>(b[o + 2])} << 8) |
           int64_t{static_cast<unsigned char>(b[o + 3])};
  };
  *w = be32(16);
  *h = be32(20);
  return true;
}

// Width and height from the first JPEG SOFn marker, or false.
bool JpegSize(std::string_view b, int64_t* w, int64_t* h) {
  size_t i = 2;
  while (i + 9 < b.size()) {
    if (static_cast<unsigned char>(b[i]) != 0xFF) return false;
    unsigned char m = static_cast<unsigned char>(b[i + 1]);
    if (m == 0xFF) {
      ++i;
      continue;
    }
    size_t len =
        (size_t{static_cast<unsigned char>(b[i + 2])} << 8) | static_cast<unsigned char>(b[i + 3]);
    bool sof = m >= 0xC0 && m <= 0xCF && m != 0xC4 && m != 0xC8 && m != 0xCC;
    if (sof) {
      *h = (int64_t{static_cast<unsigned char>(b[i + 5])} << 8) |
           static_cast<unsigned char>(b[i + 6]);
      *w = (int64_t{static_cast<unsigned char>(b[i + 7])} << 8) |
           static_cast<unsigned char>(b[i + 8]);
      return true;
    }
    if (len < 2) return false;
    i += 2 + len;
  }
  return false;
}

}  // namespace

Status ValidateAuditKey(std::string_view key, std::string_view field) {
  if (key.empty()) return Bad(field, "empty");
  if (key.size() > kMaxAuditKeyLength) {
    return Bad(field, "longer than " + std::to_string(kMaxAuditKeyLength) + " characters (" +
                          std::to_string(key.size()) + ")");
  }
  for (size_t i = 0; i < key.size(); ++i) {
    if (!KeyChar(key[i])) {
      return Bad(field, "character " + std::to_string(i) +
                            " is not one of A-Z a-z 0-9 . _ : / - (keys are instance tokens or "
                            "<scene_token>/<frame_index>/<box_index>)");
    }
  }
  return Status::Ok();
}

Status ValidateFieldLength(std::string_view value, size_t max_bytes, std::string_view field) {
  if (value.size() <= max_bytes) return Status::Ok();
  return Bad(field,
             std::to_string(value.size()) + " bytes, the limit is " + std::to_string(max_bytes));
}

Status ValidateCropImage(std::string_view bytes, int64_t max_bytes, int64_t max_pixels,
                         std::string_view field, int* width, int* height) {
  if (bytes.empty()) return Bad(field, "empty");
  if (static_cast<int64_t>(bytes.size()) > max_bytes) {
    return Bad(field,
               std::to_string(bytes.size()) + " bytes, the limit is " + std::to_string(max_bytes));
  }
  static constexpr unsigned char kPng[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1A, '\n'};
  bool is_jpeg = bytes.size() > 3 && static_cast<unsigned char>(bytes[0]) == 0xFF &&
                 static_cast<unsigned char>(bytes[1]) == 0xD8 &&
                 static_cast<unsigned char>(bytes[2]) == 0xFF;
  bool is_png =
      bytes.size() > 8 && std::equal(kPng, kPng + 8, bytes.begin(), [](unsigned char a, char b) {
        return a == static_cast<unsigned char>(b);
      });
  if (!is_jpeg && !is_png) return Bad(field, "neither a JPEG nor a PNG (by its first bytes)");
  // libjpeg fills a truncated scan with grey and only warns: require the end-of-image marker.
  if (is_jpeg) {
    std::string_view tail = bytes.substr(bytes.size() > 16 ? bytes.size() - 16 : 0);
    if (tail.find("\xFF\xD9") == std::string_view::npos) {
      return Bad(field, "JPEG is truncated (no end-of-image marker)");
    }
  }
  // Refuse a decompression bomb before decoding it.
  int64_t w = 0, h = 0;
  bool sized = is_png ? PngSize(bytes, &w, &h) : JpegSize(bytes, &w, &h);
  if (!sized || w <= 0 || h <= 0) return Bad(field, "no image size in the header");
  if (w * h > max_pixels) {
    return Bad(field, std::to_string(w) + "x" + std::to_string(h) + " pixels, the limit is " +
                          std::to_string(max_pixels));
  }
  // A JPEG is decoded at 1/8 scale in grey: libjpeg still reads and entropy-decodes every scan
  // (what can fail), but skips most of the inverse DCT and the colour conversion, 4-13x less
  // CPU than a full colour decode for crops of 96-400 px. A PNG is decoded fully.
  const cv::Mat encoded(1, static_cast<int>(bytes.size()), CV_8U, const_cast<char*>(bytes.data()));
  cv::Mat img;
  try {
    img = cv::imdecode(encoded, is_png ? cv::IMREAD_UNCHANGED : cv::IMREAD_REDUCED_GRAYSCALE_8);
  } catch (const cv::Exception&) {
    img = cv::Mat();
  }
  if (img.empty()) return Bad(field, std::string(is_png ? "PNG" : "JPEG") + " does not decode");
  const int64_t scale = is_png ? 1 : 8;
  if (img.cols != (w + scale - 1) / scale || img.rows != (h + scale - 1) / scale) {
    return Bad(field, "decodes to another size than its header's " + std::to_string(w) + "x" +
                          std::to_string(h));
  }
  if (width) *width = static_cast<int>(w);
  if (height) *height = static_cast<int>(h);
  return Status::Ok();
}

}  // namespace visa::server

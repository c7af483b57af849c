#include "tests/tooling/hostile_images.h"

#include <algorithm>
#include <random>
#include <stdexcept>
#include <vector>

#include <opencv2/imgcodecs.hpp>

namespace visa::testing {
namespace {

std::string Be16(int v) {
  return {static_cast<char>((v >> 8) & 0xFF), static_cast<char>(v & 0xFF)};
}

std::string Segment(unsigned char marker, const std::string& body) {
  return std::string("\xFF", 1) + static_cast<char>(marker) +
         Be16(static_cast<int>(body.size()) + 2) + body;
}

// SOI, an all-ones quantization table, SOF2 (progressive) of one 1x1-sampled component, and
// one Huffman table of each class with a single 1-bit code ('0'): DC symbol 0 (difference 0),
// AC symbol 0xE0 (an end-of-band run of 2^14 + 14 extra bits).
std::string ProgressiveHeaders(int side) {
  std::string out("\xFF\xD8", 2);
  out += Segment(0xDB, std::string(1, '\0') + std::string(64, '\x01'));
  out += Segment(0xC2, "\x08" + Be16(side) + Be16(side) + std::string("\x01\x01\x11\x00", 4));
  std::string counts(16, '\0');
  counts[0] = 1;
  out += Segment(0xC4, std::string(1, '\x00') + counts + std::string(1, '\x00'));
  out += Segment(0xC4, std::string(1, '\x10') + counts + std::string(1, '\xE0'));
  return out;
}

std::string ScanHeader(int ss, int se, int ah, int al) {
  return Segment(0xDA, std::string("\x01\x01\x00", 3) + static_cast<char>(ss) +
                           static_cast<char>(se) + static_cast<char>((ah << 4) | al));
}

// The first SOS segment's end in a JPEG, or npos.
size_t AfterFirstScanHeader(const std::string& j) {
  for (size_t i = 2; i + 4 <= j.size();) {
    if (static_cast<unsigned char>(j[i]) != 0xFF) return std::string::npos;
    const unsigned char m = static_cast<unsigned char>(j[i + 1]);
    const size_t len = (static_cast<size_t>(static_cast<unsigned char>(j[i + 2])) << 8) |
                       static_cast<unsigned char>(j[i + 3]);
    if (m == 0xDA) return i + 2 + len;
    i += 2 + len;
  }
  return std::string::npos;
}

}  // namespace

std::string EmptyScanBomb(int scans, int side) {
  std::string out = ProgressiveHeaders(side);
  const std::string sos = ScanHeader(0, 0, 0, 0);
  for (int i = 0; i < scans; ++i) out += sos;
  return out + "\xFF\xD9";
}

std::string ManyScanJpeg(int scans, int side) {
  if (side % 1024 != 0 || scans < 2 || scans > 1 + 63 * 14) {
    throw std::invalid_argument("ManyScanJpeg: side a multiple of 1024, scans in 2..883");
  }
  const int64_t blocks = int64_t{side / 8} * (side / 8);
  std::string out = ProgressiveHeaders(side);
  // DC: a 1-bit '0' (difference 0) per block.
  out += ScanHeader(0, 0, 0, 0) + std::string(static_cast<size_t>(blocks / 8), '\0');
  // AC: runs of 16384 blocks, each '0' plus 14 zero bits; padded with 1 bits to a byte.
  const int64_t bits = blocks / 16384 * 15;
  std::string runs(static_cast<size_t>((bits + 7) / 8), '\0');
  if (bits % 8 != 0) runs.back() = static_cast<char>((1 << (8 - bits % 8)) - 1);
  int left = scans - 1;
  for (int k = 1; k <= 63 && left > 0; ++k, --left) out += ScanHeader(k, k, 0, 13) + runs;
  for (int al = 12; al >= 0 && left > 0; --al) {
    for (int k = 1; k <= 63 && left > 0; ++k, --left) out += ScanHeader(k, k, al + 1, al) + runs;
  }
  return out + "\xFF\xD9";
}

std::string JpegClaimingSize(const std::string& jpeg, int width, int height) {
  std::string out = jpeg;
  for (size_t i = 2; i + 9 < out.size();) {
    const unsigned char m = static_cast<unsigned char>(out[i + 1]);
    if (m >= 0xC0 && m <= 0xC2) {
      const std::string h = Be16(height), w = Be16(width);
      out.replace(i + 5, 2, h);
      out.replace(i + 7, 2, w);
      return out;
    }
    i += 2 + ((static_cast<size_t>(static_cast<unsigned char>(out[i + 2])) << 8) |
              static_cast<unsigned char>(out[i + 3]));
  }
  throw std::invalid_argument("JpegClaimingSize: no SOF0..2 in the JPEG");
}

std::string HalfJpegWithEnd(const std::string& jpeg) {
  return jpeg.substr(0, jpeg.size() / 2) + "\xFF\xD9";
}

std::string RandomScanJpeg(const std::string& jpeg, int bytes, uint64_t seed) {
  const size_t at = AfterFirstScanHeader(jpeg);
  if (at == std::string::npos) throw std::invalid_argument("RandomScanJpeg: no scan header");
  std::mt19937_64 rng(seed);
  std::string out = jpeg.substr(0, at);
  for (int i = 0; i < bytes; ++i) out += static_cast<char>(rng() & 0xFF);
  return out + "\xFF\xD9";
}

std::string Png16Rgba(int width, int height) {
  cv::Mat m(height, width, CV_16UC4);
  for (int y = 0; y < height; ++y) {
    for (int x = 0; x < width; ++x) {
      m.at<cv::Vec<uint16_t, 4>>(y, x) = {static_cast<uint16_t>(x * 16),
                                          static_cast<uint16_t>(y * 16), 20000, 65535};
    }
  }
  std::vector<unsigned char> buf;
  if (!cv::imencode(".png", m, buf, {cv::IMWRITE_PNG_COMPRESSION, 1})) {
    throw std::runtime_error("Png16Rgba: cannot encode");
  }
  return std::string(buf.begin(), buf.end());
}

}  // namespace visa::testing

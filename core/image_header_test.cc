#include "core/image_header.h"

#include <gtest/gtest.h>

#include <string>

namespace visa {
namespace {

std::string Be16(int v) { return {static_cast<char>(v >> 8), static_cast<char>(v & 0xFF)}; }
std::string Be32(uint32_t v) { return Be16(static_cast<int>(v >> 16)) + Be16(v & 0xFFFF); }

std::string PngHeader(uint32_t w, uint32_t h) {
  return std::string("\x89PNG\r\n\x1A\n", 8) + Be32(13) + "IHDR" + Be32(w) + Be32(h) +
         std::string("\x08\x02\0\0\0", 5) + Be32(0);
}

// SOI, an APP1 segment of `app_bytes`, a SOF of the given type and size.
std::string JpegHeader(int sof, int w, int h, int app_bytes = 20) {
  return std::string("\xFF\xD8", 2) + "\xFF\xE1" + Be16(app_bytes + 2) +
         std::string(static_cast<size_t>(app_bytes), 'x') + "\xFF" + static_cast<char>(sof) +
         Be16(11) + "\x08" + Be16(h) + Be16(w) + std::string("\x01\x01\x11\x00", 4);
}

TEST(ImageHeader, FormatBySignature) {
  EXPECT_EQ(ImageFormatOf(JpegHeader(0xC0, 1, 1)), ImageFormat::kJpeg);
  EXPECT_EQ(ImageFormatOf(PngHeader(1, 1)), ImageFormat::kPng);
  EXPECT_EQ(ImageFormatOf("GIF89a......"), ImageFormat::kUnknown);
  EXPECT_EQ(ImageFormatOf(""), ImageFormat::kUnknown);
  EXPECT_STREQ(MediaTypeOf(ImageFormat::kPng), "image/png");
  EXPECT_STREQ(MediaTypeOf(ImageFormat::kJpeg), "image/jpeg");
}

TEST(ImageHeader, SizeFromTheFrameHeaderOrIhdr) {
  for (int sof : {0xC0, 0xC1, 0xC2, 0xC9, 0xCA}) {
    StatusOr<ImageHeader> h = ReadImageHeader(JpegHeader(sof, 4096, 300, 5000));
    ASSERT_TRUE(h.ok()) << sof << ": " << h.status().ToString();
    EXPECT_EQ(h->format, ImageFormat::kJpeg);
    EXPECT_EQ(h->width, 4096);
    EXPECT_EQ(h->height, 300);
  }
  StatusOr<ImageHeader> p = ReadImageHeader(PngHeader(30000, 20000));
  ASSERT_TRUE(p.ok()) << p.status().ToString();
  EXPECT_EQ(p->format, ImageFormat::kPng);
  EXPECT_EQ(p->width, 30000);
  EXPECT_EQ(p->height, 20000);
}

TEST(ImageHeader, MissingOrZeroSizesAreRefused) {
  std::string no_sof = JpegHeader(0xC0, 10, 10).substr(0, 26);
  std::string not_ihdr = PngHeader(5, 5);
  not_ihdr[12] = 'X';
  for (const std::string& bad :
       {std::string("not an image at all"), no_sof, not_ihdr, JpegHeader(0xC0, 0, 10),
        PngHeader(5, 0), PngHeader(0x80000000u, 1), PngHeader(5, 5).substr(0, 20)}) {
    StatusOr<ImageHeader> h = ReadImageHeader(bad);
    EXPECT_EQ(h.status().code(), StatusCode::kInvalidArgument) << bad.size();
    EXPECT_FALSE(h.status().message().empty());
  }
}

}  // namespace
}  // namespace visa

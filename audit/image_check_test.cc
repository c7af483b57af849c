// The intake's image check against hostile images (tests/tooling/hostile_images.h): each is
// refused, cheaply, naming what is wrong; real JPEGs and PNGs at the limits pass.
#include "audit/image_check.h"

#include <gtest/gtest.h>

#include <chrono>

#include "audit/limits.h"
#include "sim/painted_crop.h"
#include "tests/tooling/hostile_images.h"

namespace visa::audit {
namespace {

using Clock = std::chrono::steady_clock;
using sim::CropSpec;

double Seconds(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

std::string Crop183x112() { return sim::PaintCropJpeg({.width = 183, .height = 112}); }

void ExpectRefused(const std::string& image, const std::string& what, const char* name) {
  Status s = ValidateCropImage(image, Limits{}, "image");
  EXPECT_EQ(s.code(), StatusCode::kInvalidArgument) << name;
  EXPECT_EQ(s.message().rfind("image: ", 0), 0u) << name << ": " << s.message();
  EXPECT_NE(s.message().find(what), std::string::npos) << name << ": " << s.message();
}

TEST(ImageCheckTest, TheEmptyScanBombIsRefusedAtItsFirstScan) {
  const std::string bomb = testing::EmptyScanBomb(4000);
  ASSERT_LT(bomb.size(), 50000u);
  const auto t0 = Clock::now();
  ExpectRefused(bomb, "JPEG does not decode cleanly", "4000 empty scans");
  // libjpeg used to walk the 4096x4096 coefficient buffer 4000 times (~5 s).
  EXPECT_LT(Seconds(t0), 1.0);
}

TEST(ImageCheckTest, WellFormedScansPastTheLimitAreRefusedNamingIt) {
  Limits lim;
  ASSERT_EQ(lim.max_jpeg_scans, 100);
  int w = 0, h = 0;
  // Every scan is well formed: up to the limit the image passes...
  for (int scans : {12, 100}) {
    Status s = ValidateCropImage(testing::ManyScanJpeg(scans, 1024), lim, "image", &w, &h);
    EXPECT_TRUE(s.ok()) << scans << " scans: " << s.ToString();
    EXPECT_EQ(w, 1024);
    EXPECT_EQ(h, 1024);
  }
  // ...one more is refused, and at the pixel limit 800 cost no more than 101: the check stops
  // at scan 101.
  double secs[2];
  int i = 0;
  for (int scans : {101, 800}) {
    const std::string jpeg = testing::ManyScanJpeg(scans);
    const auto t0 = Clock::now();
    ExpectRefused(jpeg, "more than 100 scans", "many scans");
    secs[i++] = Seconds(t0);
    ExpectRefused(jpeg, "limits.max_jpeg_scans", "many scans");
  }
  EXPECT_LT(secs[1], 3 * secs[0] + 0.5) << "101 scans: " << secs[0] << " s, 800: " << secs[1];
  lim.max_jpeg_scans = 10;
  Status s = ValidateCropImage(testing::ManyScanJpeg(12, 1024), lim, "image");
  EXPECT_NE(s.message().find("more than 10 scans"), std::string::npos) << s.ToString();
}

TEST(ImageCheckTest, JpegsWhoseDataDoesNotCoverTheirHeaderAreRefused) {
  const std::string real = Crop183x112();
  int w = 0, h = 0;
  ASSERT_TRUE(ValidateCropImage(real, Limits{}, "image", &w, &h).ok());
  EXPECT_EQ(w, 183);
  ExpectRefused(testing::JpegClaimingSize(real, 4096, 4096), "premature end of data segment",
                "4096x4096 over 183x112 of data");
  ExpectRefused(testing::HalfJpegWithEnd(real), "JPEG does not decode cleanly", "half + FF D9");
  ExpectRefused(real.substr(0, real.size() - 2), "JPEG does not decode cleanly", "no EOI");
  for (uint64_t seed = 1; seed <= 20; ++seed) {
    SCOPED_TRACE(seed);
    ExpectRefused(testing::RandomScanJpeg(real, 3000, seed), "JPEG does not decode cleanly",
                  "random scan data + FF D9");
  }
}

TEST(ImageCheckTest, APngAtThePixelLimitDecodesRowByRowAndOneOverIsRefusedFromItsHeader) {
  const std::string png = testing::Png16Rgba(4096, 4096);
  Limits lim;
  int w = 0, h = 0;
  Status s = ValidateCropImage(png, lim, "image", &w, &h);
  ASSERT_TRUE(s.ok()) << s.ToString();
  EXPECT_EQ(w, 4096);
  EXPECT_EQ(h, 4096);
  // Truncated or with a broken IDAT, it is refused.
  ExpectRefused(png.substr(0, png.size() / 2), "PNG does not decode", "half a PNG");
  std::string flipped = png;
  flipped[flipped.size() / 2] ^= 0x55;
  ExpectRefused(flipped, "PNG does not decode", "a flipped IDAT byte");
  // One pixel over the limit, it is refused from IHDR before any decode: the broken IDAT is
  // never reached.
  lim.max_image_pixels = 4096 * 4096 - 1;
  for (const std::string* p : {&png, static_cast<const std::string*>(&flipped)}) {
    s = ValidateCropImage(*p, lim, "image");
    EXPECT_NE(s.message().find("4096x4096 pixels, the limit is 16777215 (limits.max_image_pixels)"),
              std::string::npos)
        << s.ToString();
  }
}

TEST(ImageCheckTest, SidesOverJpegsMaximumAreRefusedForPngToo) {
  // 70000 x 10 is under the pixel limit but over kMaxImageSide.
  std::string png = testing::Png16Rgba(8, 8);
  png[16] = 0;
  png[17] = 0x01;
  png[18] = 0x11;
  png[19] = 0x70;
  ExpectRefused(png, "a side over 65535", "70000 wide");
}

}  // namespace
}  // namespace visa::audit

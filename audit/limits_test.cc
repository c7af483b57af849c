#include "audit/limits.h"

#include <gtest/gtest.h>

#include <opencv2/imgcodecs.hpp>
#include <utility>
#include <vector>

namespace visa::audit {
namespace {

std::string Encode(const char* ext, int w, int h) {
  cv::Mat m(h, w, CV_8UC3, cv::Scalar(30, 200, 90));
  std::vector<unsigned char> buf;
  EXPECT_TRUE(cv::imencode(ext, m, buf));
  return std::string(buf.begin(), buf.end());
}

TEST(LimitsTest, AuditKeys) {
  EXPECT_TRUE(ValidateAuditKey("e93e98b63d3b40209056d129dc53ceee", "k").ok());
  EXPECT_TRUE(ValidateAuditKey("scene-1/12/3", "k").ok());
  EXPECT_TRUE(ValidateAuditKey(std::string(256, 'a'), "k").ok());
  // A further view: the instance's key and "#v1" .. "#v7"; nothing else with '#'.
  EXPECT_TRUE(ValidateAuditKey("e93e98b63d3b40209056d129dc53ceee#v2", "k").ok());
  EXPECT_FALSE(ValidateAuditKey("e93e#v0", "k").ok());
  EXPECT_FALSE(ValidateAuditKey("e93e#v8", "k").ok());
  EXPECT_FALSE(ValidateAuditKey("#v1", "k").ok());
  for (std::string bad :
       {std::string(), std::string(257, 'a'), std::string("a b"), std::string("a\nb"),
        std::string("ключ"), std::string("a\0b", 3), std::string("a;DROP")}) {
    Status s = ValidateAuditKey(bad, "audit_keys[2]");
    EXPECT_EQ(s.code(), StatusCode::kInvalidArgument) << bad;
    EXPECT_EQ(s.message().rfind("audit_keys[2]: ", 0), 0u) << s.message();
  }
}

TEST(LimitsTest, RealJpegAndPngPassWithTheirSize) {
  int w = 0, h = 0;
  Limits lim;
  lim.max_image_bytes = lim.max_image_pixels = 1 << 20;
  ASSERT_TRUE(ValidateCropImage(Encode(".jpg", 64, 48), lim, "image", &w, &h).ok());
  EXPECT_EQ(w, 64);
  EXPECT_EQ(h, 48);
  ASSERT_TRUE(ValidateCropImage(Encode(".png", 33, 17), lim, "image", &w, &h).ok());
  EXPECT_EQ(w, 33);
  EXPECT_EQ(h, 17);
  // Sizes that are not multiples of the 1/8-scale decode's blocks.
  for (auto [cw, ch] : {std::pair{333, 17}, std::pair{1, 1}, std::pair{9, 250}}) {
    Status s = ValidateCropImage(Encode(".jpg", cw, ch), lim, "image", &w, &h);
    ASSERT_TRUE(s.ok()) << cw << "x" << ch << ": " << s.ToString();
    EXPECT_EQ(w, cw);
    EXPECT_EQ(h, ch);
  }
}

TEST(LimitsTest, BadImagesAreInvalidArgumentNamingTheField) {
  std::string jpeg = Encode(".jpg", 64, 48);
  std::string png = Encode(".png", 64, 48);
  std::string bomb_header = png;  // claims 100000 x 100000 pixels
  for (int i : {16, 20}) {
    bomb_header[i] = 0;
    bomb_header[i + 1] = 0x01;
    bomb_header[i + 2] = static_cast<char>(0x86);
    bomb_header[i + 3] = static_cast<char>(0xA0);
  }
  struct Case {
    const char* name;
    std::string bytes;
    int64_t max_bytes;
  };
  const Case cases[] = {
      {"empty", "", 1 << 20},
      {"text", "hello, this is not an image", 1 << 20},
      {"too large", jpeg, static_cast<int64_t>(jpeg.size()) - 1},
      {"truncated jpeg", jpeg.substr(0, jpeg.size() / 2), 1 << 20},
      {"truncated png", png.substr(0, png.size() / 2), 1 << 20},
      {"jpeg signature then garbage", std::string("\xFF\xD8\xFF\xE0garbage\xFF\xD9", 13), 1 << 20},
      {"png header claiming 10^10 pixels", bomb_header, 1 << 20},
  };
  for (const Case& c : cases) {
    Limits lim;
    lim.max_image_bytes = c.max_bytes;
    Status s = ValidateCropImage(c.bytes, lim, "crops[0].image");
    EXPECT_EQ(s.code(), StatusCode::kInvalidArgument) << c.name;
    EXPECT_EQ(s.message().rfind("crops[0].image: ", 0), 0u) << c.name << ": " << s.message();
  }
}

TEST(LimitsTest, ImageBytesAndPixelLimitsAreInclusive) {
  const std::string jpeg = Encode(".jpg", 64, 48);
  const int64_t size = static_cast<int64_t>(jpeg.size());
  for (int64_t max_bytes : {size - 1, size, size + 1}) {
    Limits lim;
    lim.max_image_bytes = max_bytes;
    EXPECT_EQ(ValidateCropImage(jpeg, lim, "image").ok(), max_bytes >= size)
        << "limit " << max_bytes << " for " << size << " bytes";
  }
  for (int64_t max_pixels : {64 * 48 - 1, 64 * 48, 64 * 48 + 1}) {
    Limits lim;
    lim.max_image_pixels = max_pixels;
    Status s = ValidateCropImage(jpeg, lim, "image");
    EXPECT_EQ(s.ok(), max_pixels >= 64 * 48) << "limit " << max_pixels << ": " << s.ToString();
  }
}

TEST(Limits, FieldLengthNamesTheFieldAndTheLimit) {
  EXPECT_TRUE(ValidateFieldLength(std::string(kMaxNameFieldBytes, 'c'), kMaxNameFieldBytes,
                                  "record.category_name")
                  .ok());
  Status s = ValidateFieldLength(std::string(kMaxNameFieldBytes + 1, 'c'), kMaxNameFieldBytes,
                                 "record.category_name");
  EXPECT_EQ(s.code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(s.message(), "record.category_name: 257 bytes, the limit is 256");
}

}  // namespace
}  // namespace visa::audit

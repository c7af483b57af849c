#include "audit/crop_resize.h"

#include <gtest/gtest.h>

#include <opencv2/imgcodecs.hpp>

#include "core/image_header.h"

namespace visa::audit {
namespace {

std::string Encode(int w, int h, const char* ext) {
  cv::Mat img(h, w, CV_8UC3);
  cv::randu(img, 0, 255);
  std::vector<uchar> buf;
  EXPECT_TRUE(cv::imencode(ext, img, buf));
  return std::string(buf.begin(), buf.end());
}

ImageHeader HeaderOf(const std::string& bytes) {
  StatusOr<ImageHeader> h = ReadImageHeader(bytes);
  EXPECT_TRUE(h.ok()) << h.status().ToString();
  return h.ok() ? *h : ImageHeader{};
}

TEST(CropResize, OverTheBudgetIsResizedKeepingTheAspectRatio) {
  for (const char* ext : {".jpg", ".png"}) {
    const std::string crop = Encode(400, 100, ext);
    std::string out = crop;
    Status s = ResizeToPixelBudget(10000, &out);
    ASSERT_TRUE(s.ok()) << s.ToString();
    ImageHeader h = HeaderOf(out);
    EXPECT_EQ(h.format, HeaderOf(crop).format) << ext;
    EXPECT_EQ(h.width, 200) << ext;
    EXPECT_EQ(h.height, 50) << ext;
    // It still decodes.
    EXPECT_FALSE(
        cv::imdecode(std::vector<uchar>(out.begin(), out.end()), cv::IMREAD_COLOR).empty());
  }
}

TEST(CropResize, WithinTheBudgetOrOffIsUntouched) {
  const std::string crop = Encode(120, 80, ".jpg");
  for (int64_t budget : {int64_t{0}, int64_t{120 * 80}, int64_t{1} << 40}) {
    std::string out = crop;
    Status s = ResizeToPixelBudget(budget, &out);
    ASSERT_TRUE(s.ok()) << s.ToString();
    EXPECT_EQ(out, crop) << budget;
  }
}

TEST(CropResize, AnUnreadableImageIsAnErrorAndStaysAsItWas) {
  std::string bad = "not an image";
  EXPECT_EQ(ResizeToPixelBudget(100, &bad).code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(bad, "not an image");
}

}  // namespace
}  // namespace visa::audit

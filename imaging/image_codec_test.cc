// The loaded codecs give what OpenCV's own functions give (this test links imgcodecs too),
// and they round-trip an image.
#include "imaging/image_codec.h"

#include <dlfcn.h>
#include <gtest/gtest.h>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

namespace visa::imaging {
namespace {

TEST(ImageCodecTest, TheLoadedFunctionsGiveWhatOpenCVsOwnGive) {
  cv::Mat img(16, 24, CV_8UC3, cv::Scalar(10, 200, 30));
  cv::circle(img, {12, 8}, 5, cv::Scalar(250, 20, 90), -1);
  std::vector<uchar> ours, theirs;
  ASSERT_TRUE(Encode(".jpg", img, ours, {cv::IMWRITE_JPEG_QUALITY, 93}));
  EXPECT_EQ(LoadError(), "");
  ASSERT_TRUE(cv::imencode(".jpg", img, theirs, {cv::IMWRITE_JPEG_QUALITY, 93}));
  EXPECT_EQ(ours, theirs);
  cv::Mat a = Decode(ours, cv::IMREAD_UNCHANGED), b = cv::imdecode(theirs, cv::IMREAD_UNCHANGED);
  ASSERT_EQ(a.size(), b.size());
  EXPECT_EQ(cv::norm(a, b, cv::NORM_INF), 0);
  const std::string dir = ::testing::TempDir();
  ASSERT_TRUE(Write(dir + "/ours.png", img));
  ASSERT_TRUE(cv::imwrite(dir + "/theirs.png", img));
  EXPECT_EQ(cv::norm(cv::imread(dir + "/ours.png"), cv::imread(dir + "/theirs.png"), cv::NORM_INF),
            0);
  // The library the build found, opened once (the test links it too: the same one).
  void* lib = dlopen(LibraryName(), RTLD_NOW | RTLD_NOLOAD);
  ASSERT_NE(lib, nullptr) << LibraryName();
  dlclose(lib);
}

TEST(ImageCodecTest, RoundTripsAndRefusesWhatIsNoImage) {
  cv::Mat img(9, 13, CV_8UC3, cv::Scalar(1, 2, 3));
  std::vector<uchar> png;
  ASSERT_TRUE(Encode(".png", img, png));
  cv::Mat back = Decode(png, cv::IMREAD_COLOR);
  ASSERT_EQ(back.size(), img.size());
  EXPECT_EQ(cv::norm(back, img, cv::NORM_INF), 0);
  std::vector<uchar> jpg;
  ASSERT_TRUE(Encode(".jpg", img, jpg, {cv::IMWRITE_JPEG_QUALITY, 90}));
  EXPECT_EQ(Decode(jpg, cv::IMREAD_COLOR).size(), img.size());
  const std::vector<uchar> junk = {'n', 'o', 't', ' ', 'a', 'n', ' ', 'i', 'm', 'a', 'g', 'e'};
  EXPECT_TRUE(Decode(junk, cv::IMREAD_COLOR).empty());
}

}  // namespace
}  // namespace visa::imaging

#include "sim/painted_crop.h"

#include <algorithm>
#include <random>
#include <vector>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "sim/appearance.h"

namespace visa::sim {
namespace {

cv::Scalar Bgr(const std::array<uint8_t, 3>& rgb) { return cv::Scalar(rgb[2], rgb[1], rgb[0]); }

}  // namespace

cv::Mat PaintCrop(const CropSpec& s) {
  cv::Mat img(std::max(1, s.height), std::max(1, s.width), CV_8UC3);
  std::mt19937_64 rng(s.seed);
  std::uniform_real_distribution<double> value(0.3, 0.6), hue(0, 360);
  const double bg_hue = hue(rng);
  for (int y = 0; y < img.rows; ++y) {
    for (int x = 0; x < img.cols; ++x) {
      auto rgb = HsvToRgb(bg_hue, 0.08, value(rng) * std::max(0.2, s.shade / 0.8));
      img.at<cv::Vec3b>(y, x) = cv::Vec3b(rgb[2], rgb[1], rgb[0]);
    }
  }
  const int bw = std::max(1, static_cast<int>(s.fill * img.cols));
  const int bh = std::max(1, static_cast<int>(s.fill * img.rows));
  int x0 = (img.cols - bw) / 2 + static_cast<int>(s.cut * bw);
  const int y0 = (img.rows - bh) / 2;
  if (s.cut > 0) x0 = std::max(x0, img.cols - bw + static_cast<int>(s.cut * bw));
  // Lit top face and a darker side face.
  const int split = y0 + bh / 3;
  cv::rectangle(img, cv::Rect(x0, y0, bw, split - y0), Bgr(ClassColor(s.cls, s.shade)), cv::FILLED);
  cv::rectangle(img, cv::Rect(x0, split, bw, y0 + bh - split),
                Bgr(ClassColor(s.cls, s.shade * 0.8)), cv::FILLED);
  if (s.occlusion > 0) {
    const int ow = static_cast<int>(s.occlusion * bw);
    auto grey = HsvToRgb(0, 0.05, 0.45);
    cv::rectangle(img, cv::Rect(x0, 0, ow, img.rows), Bgr(grey), cv::FILLED);
  }
  return img;
}

std::string PaintCropJpeg(const CropSpec& spec, int quality) {
  std::vector<uchar> buf;
  cv::imencode(".jpg", PaintCrop(spec), buf, {cv::IMWRITE_JPEG_QUALITY, quality});
  return std::string(buf.begin(), buf.end());
}

}  // namespace visa::sim

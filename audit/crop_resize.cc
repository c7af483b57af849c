#include "audit/crop_resize.h"

#include <vector>

#include <opencv2/imgcodecs.hpp>  // the flags; the codecs through imaging/image_codec.h
#include <opencv2/imgproc.hpp>

#include "core/image_header.h"
#include "core/pixel_budget.h"
#include "imaging/image_codec.h"

namespace visa::audit {

Status ResizeToPixelBudget(int64_t max_pixels, std::string* image) {
  if (max_pixels <= 0) return Status::Ok();
  StatusOr<ImageHeader> h = ReadImageHeader(*image);
  if (!h.ok()) return Status::InvalidArgument("crop image: " + h.status().message());
  if (h->width * h->height <= max_pixels) return Status::Ok();
  cv::Mat img = imaging::Decode(cv::_InputArray(reinterpret_cast<const uchar*>(image->data()),
                                                static_cast<int>(image->size())),
                                cv::IMREAD_UNCHANGED);
  if (img.empty()) return Status::InvalidArgument("crop image: does not decode");
  const PixelSize s = FitPixelBudget(img.cols, img.rows, max_pixels);
  cv::Mat small;
  cv::resize(img, small, cv::Size(s.width, s.height), 0, 0, cv::INTER_AREA);
  std::vector<uchar> out;
  const bool png = h->format == ImageFormat::kPng;
  if (!imaging::Encode(png ? ".png" : ".jpg", small, out,
                       png ? std::vector<int>{} : std::vector<int>{cv::IMWRITE_JPEG_QUALITY, 90})) {
    return Status::Internal("crop image: cannot encode the resized image");
  }
  image->assign(out.begin(), out.end());
  return Status::Ok();
}

}  // namespace visa::audit

// Test crops painted in the appearance code's colours (appearance.h), for the VLM client and
// simulator tests until the synthetic dataset generator provides real generated crops: a
// low-saturation noisy background with an object box of the class's hue on two faces of
// different shade, optionally dark, cut by the crop border, or hidden behind a grey occluder.
//
//   std::string jpeg = PaintCropJpeg({.cls = ObjectClass::kBus, .seed = 3});
//
// Thread safety: pure functions.
#ifndef VISA_SIM_PAINTED_CROP_H_
#define VISA_SIM_PAINTED_CROP_H_

#include <cstdint>
#include <string>

#include <opencv2/core.hpp>

#include "core/taxonomy.h"

namespace visa::sim {

struct CropSpec {
  ObjectClass cls = ObjectClass::kCar;
  int width = 96;
  int height = 96;
  double shade = 0.8;    // brightness of the lit face, [0,1] (kMinShade..kMaxShade normally)
  double fill = 0.75;    // object box side as a share of the crop side
  double cut = 0;        // share of the object box pushed past the right border
  double occlusion = 0;  // share of the object box covered by a grey occluder
  uint64_t seed = 1;     // background noise
};

cv::Mat PaintCrop(const CropSpec& spec);  // BGR, 8 bits
std::string PaintCropJpeg(const CropSpec& spec, int quality = 90);

}  // namespace visa::sim

#endif  // VISA_SIM_PAINTED_CROP_H_

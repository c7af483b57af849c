// What the VLM simulator "sees" in a crop: it looks only at the pixels (never at a label) and
// answers like the paper's teacher. Saturated pixels are object pixels (appearance.h); their
// mean hue names the class (NearestClassByHue). Reliability falls with small, dark, cut
// (object touching the crop border) and occluded (few object pixels) crops and maps to
// visibility clear / partial / poor; the lower it is, the more hue noise is added before the
// class is chosen, so mistakes stay among hue neighbours, i.e. inside the confusable groups.
// The attributes are the default matrix row of the chosen class.
//
//   cv::Mat bgr = cv::imdecode(bytes, cv::IMREAD_COLOR);
//   SimAnswer a = JudgeCrop(bgr, seed ^ image_hash);  // same pixels + seed -> same answer
//   nlohmann::json j = SimAnswerToJson(a, /*prompt_spelling=*/false);
//
// Thread safety: pure functions.
#ifndef VISA_SIM_VLM_SIM_JUDGE_H_
#define VISA_SIM_VLM_SIM_JUDGE_H_

#include <cstdint>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>

#include "core/records.h"
#include "core/taxonomy.h"

namespace visa::sim {

// The pixel measurements behind an answer (exposed for tests and the reason text).
struct CropFeatures {
  int width = 0, height = 0;
  double object_fraction = 0;  // share of pixels that are saturated (object) pixels
  double mean_hue = 0;         // circular mean hue of object pixels, degrees
  double brightness = 0;       // mean HSV value of object pixels, [0,1]
  double edge_fraction = 0;    // share of border pixels that are object pixels (cut)
};

struct SimAnswer {
  CropFeatures features;
  ObjectClass cls = ObjectClass::kCar;
  double confidence = 0;
  std::vector<Confusion> confusions;  // at most 3, not cls, best first
  std::string subtype;
  double motion_likelihood = 0;
  Visibility visibility = Visibility::kPoor;
  double reliability = 0;
  std::string reason;
};

CropFeatures MeasureCrop(const cv::Mat& bgr);
// `seed` drives the hue noise; equal pixels and seed give an equal answer.
SimAnswer JudgeCrop(const cv::Mat& bgr, uint64_t seed);
// An answer drawn from `seed` alone (the simulator's seed mixed with the image's hash), no pixel
// read: the cheap answer of `--answer-mode hash`, for benchmarks of the clients. Always a valid
// answer (a class, its confidence, one confusion, the class's default attributes); features zero.
SimAnswer HashedAnswer(uint64_t seed);

// The answer as the model's JSON object (the prompt's field names). prompt_spelling: attribute
// keys as the prompt spells them ("vehicle-like") instead of the canonical keys.
nlohmann::json SimAnswerToJson(const SimAnswer& a, bool prompt_spelling);

}  // namespace visa::sim

#endif  // VISA_SIM_VLM_SIM_JUDGE_H_

#include "sim/vlm_sim_judge.h"

#include <gtest/gtest.h>

#include <vector>

#include <opencv2/imgcodecs.hpp>

#include "sim/appearance.h"
#include "sim/painted_crop.h"

namespace visa::sim {
namespace {

cv::Mat ThroughJpeg(const CropSpec& spec) {
  std::string jpeg = PaintCropJpeg(spec);
  std::vector<uchar> raw(jpeg.begin(), jpeg.end());
  return cv::imdecode(raw, cv::IMREAD_COLOR);
}

TEST(VlmSimJudge, ClearCropsOfEveryClassAreRecognizedFromPixels) {
  for (int i = 0; i < kNumObjectClasses; ++i) {
    const ObjectClass c = ObjectClassAt(i);
    for (uint64_t seed = 1; seed <= 5; ++seed) {
      SimAnswer a = JudgeCrop(ThroughJpeg({.cls = c, .seed = seed}), seed * 31);
      EXPECT_EQ(a.cls, c) << ObjectClassName(c) << " seed " << seed;
      EXPECT_EQ(a.visibility, Visibility::kClear) << ObjectClassName(c);
      EXPECT_GE(a.reliability, 0.8) << ObjectClassName(c);
      EXPECT_GE(a.confidence, 0.7) << ObjectClassName(c);
      EXPECT_NEAR(HueDistance(a.features.mean_hue, ClassHue(c)), 0, 4) << ObjectClassName(c);
    }
  }
}

TEST(VlmSimJudge, ReliabilityFallsWithSmallDarkCutAndOccludedCrops) {
  const ObjectClass c = ObjectClass::kBus;
  const double clear = JudgeCrop(ThroughJpeg({.cls = c}), 1).reliability;
  const double small = JudgeCrop(ThroughJpeg({.cls = c, .width = 20, .height = 20}), 1).reliability;
  const double dark = JudgeCrop(ThroughJpeg({.cls = c, .shade = 0.2}), 1).reliability;
  const double cut = JudgeCrop(ThroughJpeg({.cls = c, .fill = 0.9, .cut = 0.4}), 1).reliability;
  const double hidden = JudgeCrop(ThroughJpeg({.cls = c, .occlusion = 0.92}), 1).reliability;
  EXPECT_GT(clear, 0.8);
  for (double r : {small, dark, cut, hidden}) EXPECT_LT(r, clear - 0.2);
  SimAnswer poor = JudgeCrop(
      ThroughJpeg({.cls = c, .width = 18, .height = 18, .shade = 0.2, .occlusion = 0.8}), 1);
  EXPECT_EQ(poor.visibility, Visibility::kPoor);
  EXPECT_LT(poor.confidence, 0.5);
}

TEST(VlmSimJudge, MistakesStayInsideTheConfusableGroup) {
  // Poor crops of a large vehicle: the answer is sometimes wrong, but always a large vehicle.
  int wrong = 0;
  for (uint64_t seed = 1; seed <= 200; ++seed) {
    SimAnswer a = JudgeCrop(ThroughJpeg({.cls = ObjectClass::kTruck,
                                         .width = 18,
                                         .height = 18,
                                         .shade = 0.25,
                                         .occlusion = 0.7,
                                         .seed = seed}),
                            seed);
    const bool large = a.cls == ObjectClass::kBus || a.cls == ObjectClass::kTruck ||
                       a.cls == ObjectClass::kTrailer || a.cls == ObjectClass::kConstructionVehicle;
    EXPECT_TRUE(large) << ObjectClassName(a.cls);
    wrong += a.cls != ObjectClass::kTruck;
    ASSERT_FALSE(a.confusions.empty());
    EXPECT_NE(a.confusions[0].cls, a.cls);
  }
  EXPECT_GT(wrong, 10);
  EXPECT_LT(wrong, 180);
}

TEST(VlmSimJudge, SameInputSameAnswerAndAttributesFollowTheMatrix) {
  cv::Mat img = ThroughJpeg({.cls = ObjectClass::kTrafficCone, .width = 30, .height = 30});
  nlohmann::json a = SimAnswerToJson(JudgeCrop(img, 9), false);
  EXPECT_EQ(a, SimAnswerToJson(JudgeCrop(img, 9), false));
  EXPECT_EQ(a["nuScenes_class"], "traffic_cone");
  EXPECT_EQ(a["attributes"]["static_obstacle"], true);
  EXPECT_EQ(a["attributes"]["vehicle_like"], false);
  EXPECT_EQ(a["attributes"].size(), static_cast<size_t>(kNumAttributes));
  for (const char* f : {"class_confidence", "possible_confusions", "subtype", "motion_likelihood",
                        "visibility", "visual_reliability", "reason"}) {
    EXPECT_TRUE(a.contains(f)) << f;
  }
  nlohmann::json spelled = SimAnswerToJson(JudgeCrop(img, 9), true);
  EXPECT_TRUE(spelled["attributes"].contains("static obstacle") ||
              spelled["attributes"].contains("static-obstacle"));
}

TEST(VlmSimJudge, ABlankCropGetsAPoorGuess) {
  cv::Mat grey(64, 64, CV_8UC3, cv::Scalar(128, 128, 128));
  SimAnswer a = JudgeCrop(grey, 3);
  EXPECT_EQ(a.visibility, Visibility::kPoor);
  EXPECT_LT(a.reliability, 0.1);
}

}  // namespace
}  // namespace visa::sim

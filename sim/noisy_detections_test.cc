#include "sim/noisy_detections.h"

#include <gtest/gtest.h>

#include "nuscenes/reader.h"
#include "nuscenes/test_scenes.h"
#include "sim/nuscenes_tables.h"
#include "tests/tooling/subprocess.h"

namespace visa::sim {
namespace {

// Two scenes of 20 samples with a moving car and a barrier.
std::string Tables() {
  const std::string root = visa::testing::MakeTempDir("noisy");
  TablesBuilder b(8);
  b.SetRig(RealCameraRig(), RealLidarPose());
  for (const char* name : {"scene-0001", "scene-0002"}) {
    const std::string scene = b.AddScene(name);
    const std::string car = b.AddInstance("vehicle.car"),
                      bar = b.AddInstance("movable_object.barrier");
    for (int i = 0; i < 20; ++i) {
      const std::string s = b.AddSample(scene, 1000000 + 500000 * i, nuscenes::Pose());
      b.AddAnnotation(s, car, nuscenes::Upright(10 + 2.0 * i, 1, 1.9, 4.5, 1.6), 40, "4");
      b.AddAnnotation(s, bar, nuscenes::Upright(5, -4, 2.0, 0.5, 1.0), 10, "4");
    }
  }
  EXPECT_TRUE(b.Write(root, "v1.0-test").ok());
  return root;
}

std::unique_ptr<nuscenes::Dataset> Load(const std::string& root,
                                        std::optional<std::vector<std::string>> scenes = {}) {
  nuscenes::LoadOptions lo(root, "v1.0-test");
  lo.scene_names = scenes;
  auto ds = nuscenes::LoadDataset(lo);
  EXPECT_TRUE(ds.ok()) << ds.status().ToString();
  return std::move(*ds);
}

TEST(NoisyDetections, WithoutNoiseTheyAreTheGroundTruthWithItsVelocity) {
  auto ds = Load(Tables());
  NoiseStats st;
  tracks::Submission d = NoisyDetections(*ds, NoiseOptions(), &st);
  EXPECT_EQ(st.ground_truth, 80);
  EXPECT_EQ(st.detections, 80);
  ASSERT_EQ(d.samples.size(), 40u);
  const tracks::SubmissionBox& car = d.samples[3].boxes[0];
  EXPECT_EQ(car.translation[0], 16);
  EXPECT_EQ(car.object_class, ObjectClass::kCar);
  EXPECT_NEAR(car.velocity[0], 4, 1e-9);  // 2 m per 0.5 s
  EXPECT_NEAR(car.score, 0.95, 0.25);
  EXPECT_EQ(d.samples[3].boxes[1].object_class, ObjectClass::kBarrier);
}

TEST(NoisyDetections, EachRateDoesWhatItSays) {
  auto ds = Load(Tables());
  NoiseOptions o;
  o.miss_rate = 1;
  NoiseStats st;
  NoisyDetections(*ds, o, &st);
  EXPECT_EQ(st.detections, 0);
  EXPECT_EQ(st.missed, 80);
  o = NoiseOptions();
  o.confusion_rate = 1;
  tracks::Submission d = NoisyDetections(*ds, o, &st);
  EXPECT_EQ(d.samples[0].boxes[0].object_class, ObjectClass::kTruck);
  EXPECT_EQ(d.samples[0].boxes[1].object_class, ObjectClass::kTrafficCone);
  o = NoiseOptions();
  o.false_positives = 2;
  NoisyDetections(*ds, o, &st);
  EXPECT_GT(st.false_positives, 50);  // Poisson(2) over 40 samples
  EXPECT_LT(st.false_positives, 120);
  o = NoiseOptions();
  o.centre_sigma_m = 0.5;
  d = NoisyDetections(*ds, o, &st);
  double sum2 = 0;
  for (const auto& sb : d.samples) {
    const double x = sb.boxes[1].translation[0] - 5;  // the barrier
    sum2 += x * x;
  }
  EXPECT_NEAR(std::sqrt(sum2 / 40), 0.5, 0.2);
  o.miss_rate = 2;
  EXPECT_NE(CheckNoiseOptions(o).message().find("--miss-rate"), std::string::npos);
}

TEST(NoisyDetections, DeterministicPerSampleWhateverElseIsLoaded) {
  const std::string root = Tables();
  auto both = Load(root), one = Load(root, std::vector<std::string>{"scene-0002"});
  NoiseOptions o;
  o.centre_sigma_m = 0.3;
  o.false_positives = 1;
  o.confusion_rate = 0.2;
  const tracks::Submission a = NoisyDetections(*both, o, nullptr);
  const tracks::Submission b = NoisyDetections(*both, o, nullptr);
  EXPECT_EQ(tracks::SubmissionText(a, *both), tracks::SubmissionText(b, *both));
  const tracks::Submission c = NoisyDetections(*one, o, nullptr);
  ASSERT_EQ(c.samples.size(), 20u);
  // Scene 2's samples come out the same when scene 1 is not loaded.
  for (size_t i = 0; i < 20; ++i) {
    const auto& x = a.samples[20 + i].boxes;
    const auto& y = c.samples[i].boxes;
    ASSERT_EQ(x.size(), y.size());
    for (size_t k = 0; k < x.size(); ++k) EXPECT_EQ(x[k].translation, y[k].translation);
  }
  o.seed = 2;
  EXPECT_NE(tracks::SubmissionText(NoisyDetections(*both, o, nullptr), *both),
            tracks::SubmissionText(a, *both));
}

}  // namespace
}  // namespace visa::sim

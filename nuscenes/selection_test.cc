#include "nuscenes/selection.h"

#include <gtest/gtest.h>

#include <set>

#include "nuscenes/reader.h"
#include "nuscenes/test_scenes.h"
#include "sim/nuscenes_tables.h"
#include "tests/tooling/subprocess.h"

namespace visa::nuscenes {
namespace {

using sim::TablesBuilder;

class SelectionTest : public ::testing::Test {
 protected:
  SelectionTest() : b_(11) { b_.SetRig(sim::RealCameraRig(), sim::RealLidarPose()); }

  std::unique_ptr<Dataset> Load() {
    std::string root = visa::testing::MakeTempDir("selection");
    Status st = b_.Write(root, "v1.0-trainval");
    EXPECT_TRUE(st.ok()) << st.ToString();
    auto ds = LoadDataset({root, "v1.0-trainval"});
    EXPECT_TRUE(ds.ok()) << ds.status().ToString();
    return std::move(*ds);
  }

  const PlannedCrop* Find(const std::vector<PlannedCrop>& plan, const std::string& key) {
    for (const PlannedCrop& p : plan) {
      if (p.record.audit_key == key) return &p;
    }
    return nullptr;
  }

  std::vector<BoxView> ViewsOf(const Dataset& ds, int sample, int box_index) {
    std::vector<BoxView> out;
    for (const BoxView& v : SampleViews(ds, sample, ViewOptions())) {
      if (ds.annotation(v.annotation).box_index == box_index) out.push_back(v);
    }
    return out;
  }

  TablesBuilder b_;
  Pose ego_;  // identity: ego frame = global frame, x forward
};

TEST_F(SelectionTest, BoxBehindIsSeenByTheBackCameraOnly) {
  std::string scene = b_.AddScene("scene-0001");
  std::string s = b_.AddSample(scene, 1000, ego_);
  std::string car = b_.AddInstance("vehicle.car");
  b_.AddAnnotation(s, car, Upright(-15, 0, 1.9, 4.5, 1.6), 50, "4");
  auto ds = Load();
  auto views = ViewsOf(*ds, 0, 0);
  ASSERT_EQ(views.size(), 1u);
  EXPECT_EQ(CameraAt(views[0].camera), Channel::kCamBack);
  auto plan = PlanCrops(*ds, SelectOptions());
  ASSERT_EQ(plan.size(), 1u);
  EXPECT_EQ(plan[0].record.camera, "CAM_BACK");
  EXPECT_EQ(plan[0].record.audit_key, car);
  EXPECT_EQ(plan[0].record.annotation_class, ObjectClass::kCar);
  EXPECT_FALSE(plan[0].record.occluded);
  EXPECT_NEAR(plan[0].record.depth, 15 + 0.028, 0.1);  // CAM_BACK sits near the rear axle
  EXPECT_EQ(plan[0].record.visibility_token, "4");
}

TEST_F(SelectionTest, FullyCoveredBoxIsOccludedAndTinyBoxesAreDropped) {
  std::string scene = b_.AddScene("scene-0001");
  std::string s = b_.AddSample(scene, 1000, ego_);
  std::string truck = b_.AddInstance("vehicle.truck");
  std::string cone = b_.AddInstance("movable_object.trafficcone");
  std::string far_cone = b_.AddInstance("movable_object.trafficcone");
  b_.AddAnnotation(s, truck, Upright(8, 0, 2.5, 8, 3.5, M_PI / 2), 300, "4");  // broadside
  b_.AddAnnotation(s, cone, Upright(20, 0.2, 0.4, 0.4, 0.8), 5, "1");
  b_.AddAnnotation(s, far_cone, Upright(120, -30, 0.4, 0.4, 0.8), 1, "1");
  auto ds = Load();
  auto cone_views = ViewsOf(*ds, 0, 1);
  ASSERT_EQ(cone_views.size(), 1u);
  EXPECT_DOUBLE_EQ(cone_views[0].visibility_ratio, 0.0);
  EXPECT_TRUE(cone_views[0].occluded);
  auto plan = PlanCrops(*ds, SelectOptions());
  ASSERT_NE(Find(plan, cone), nullptr);  // every view occluded: the best available one
  EXPECT_TRUE(Find(plan, cone)->record.occluded);
  EXPECT_FALSE(Find(plan, truck)->record.occluded);
  // 120 m away a 0.4 m cone is about 4 px wide: below 24 px, no crop.
  auto far_views = ViewsOf(*ds, 0, 2);
  ASSERT_FALSE(far_views.empty());
  EXPECT_LT(far_views[0].tight.width(), 24);
  EXPECT_EQ(Find(plan, far_cone), nullptr);
  EXPECT_EQ(plan.size(), 2u);
}

TEST_F(SelectionTest, BoxSeenByTwoCamerasPicksTheLargerVisibleView) {
  std::string scene = b_.AddScene("scene-0001");
  std::string s = b_.AddSample(scene, 1000, ego_);
  std::string bus = b_.AddInstance("vehicle.bus.rigid");
  // 30 degrees to the left: in the overlap of CAM_FRONT and CAM_FRONT_LEFT.
  b_.AddAnnotation(s, bus, Upright(14, 8, 2.9, 11, 3.4, 0.2), 500, "4");
  auto ds = Load();
  auto views = ViewsOf(*ds, 0, 0);
  std::set<std::string> cams;
  const BoxView* best = nullptr;
  for (const BoxView& v : views) {
    ASSERT_TRUE(IsCandidate(*ds, v, ViewOptions()));
    cams.insert(std::string(ChannelName(CameraAt(v.camera))));
    double area = v.tight.width() * v.tight.height();
    if (!best || area > best->tight.width() * best->tight.height()) best = &v;
  }
  ASSERT_EQ(cams, (std::set<std::string>{"CAM_FRONT", "CAM_FRONT_LEFT"}));
  auto plan = PlanCrops(*ds, SelectOptions());
  ASSERT_EQ(plan.size(), 1u);
  EXPECT_EQ(plan[0].record.camera, ChannelName(CameraAt(best->camera)));
  EXPECT_EQ(plan[0].record.tight_box, best->tight);
}

TEST_F(SelectionTest, TrackPicksItsBestFrameAndSkipsAnOccludedOne) {
  std::string scene = b_.AddScene("scene-0001");
  std::string car = b_.AddInstance("vehicle.car");
  std::string wall = b_.AddInstance("vehicle.truck");
  const double xs[] = {40, 12, 20, 30};  // frame 1 is nearest but hidden behind a truck
  for (int i = 0; i < 4; ++i) {
    std::string s = b_.AddSample(scene, 1000 + i * 500000, ego_);
    b_.AddAnnotation(s, car, Upright(xs[i], 0, 1.9, 4.5, 1.6), 30, "4");
    if (i == 1) b_.AddAnnotation(s, wall, Upright(6, 0, 2.5, 10, 4, M_PI / 2), 900, "4");
  }
  auto ds = Load();
  auto plan = PlanCrops(*ds, SelectOptions());
  const PlannedCrop* c = Find(plan, car);
  ASSERT_NE(c, nullptr);
  EXPECT_EQ(c->record.frame_index, 2);
  EXPECT_EQ(c->record.camera, "CAM_FRONT");
  EXPECT_FALSE(c->record.occluded);
  // The largest-area ablation ignores occlusion: the nearest frame.
  SelectOptions largest;
  largest.mode = SelectMode::kLargest;
  EXPECT_EQ(Find(PlanCrops(*ds, largest), car)->record.frame_index, 1);
  // Random: fixed by the seed, and over seeds it visits several frames.
  SelectOptions random;
  random.mode = SelectMode::kRandom;
  std::set<int> frames;
  for (uint64_t seed = 0; seed < 32; ++seed) {
    random.seed = seed;
    int f = Find(PlanCrops(*ds, random), car)->record.frame_index;
    EXPECT_EQ(Find(PlanCrops(*ds, random), car)->record.frame_index, f);
    frames.insert(f);
  }
  EXPECT_GE(frames.size(), 3u);
}

TEST_F(SelectionTest, CropRecordFieldsAndPadding) {
  std::string scene = b_.AddScene("scene-0001");
  std::string s = b_.AddSample(scene, 1000, ego_);
  b_.AddAnnotation(s, "", Upright(10, 0, 0.6, 0.7, 1.8), 9, "3");  // no instance token
  auto ds = Load();
  auto plan = PlanCrops(*ds, SelectOptions());
  ASSERT_EQ(plan.size(), 0u);  // a box without instance has no category: not audited
  Box2D t{100, 200, 300, 260};
  Box2D p = PaddedBox(t, 1600, 900, ViewOptions());
  EXPECT_EQ(p, (Box2D{80, 192, 320, 268}));  // 10% of 200 = 20; 10% of 60 = 6 -> 8
  EXPECT_EQ(PaddedBox({5.5, 880.2, 40, 899}, 1600, 900, ViewOptions()),
            (Box2D{0, 872, 48, 900}));  // clipped, rounded outwards
}

// ---- The lines the paper draws, on both sides and at them.

TEST_F(SelectionTest, OcclusionAtExactlyPointThreeIsNotOccludedBelowIs) {
  ViewOptions o;
  ASSERT_DOUBLE_EQ(o.occlusion_threshold, 0.3);
  EXPECT_TRUE(IsOccluded(0.29999, o));
  EXPECT_FALSE(IsOccluded(0.3, o));
  EXPECT_FALSE(IsOccluded(0.30001, o));
  EXPECT_TRUE(IsOccluded(0.0, o));
  EXPECT_FALSE(IsOccluded(1.0, o));
}

TEST_F(SelectionTest, TwoVisibleCornersAndTwentyFourPixelsAreEnoughInclusive) {
  std::string scene = b_.AddScene("scene-0001");
  std::string s = b_.AddSample(scene, 1000, ego_);
  b_.AddAnnotation(s, b_.AddInstance("vehicle.car"), Upright(15, 0, 1.9, 4.5, 1.6), 50, "4");
  b_.AddAnnotation(s, b_.AddInstance("animal"), Upright(12, 3, 0.5, 0.9, 0.6), 5, "4");
  auto ds = Load();
  ViewOptions o;
  ASSERT_EQ(o.min_visible_corners, 2);
  ASSERT_DOUBLE_EQ(o.min_box_side, 24);
  BoxView v;
  v.annotation = 0;  // the car
  v.tight = Box2D{100, 100, 140, 140};
  for (int corners : {0, 1, 2, 3, 8}) {
    v.visible_corners = corners;
    EXPECT_EQ(IsCandidate(*ds, v, o), corners >= 2) << corners << " visible corners";
  }
  v.visible_corners = 8;
  for (double side : {23.999, 24.0, 24.001}) {
    v.tight = Box2D{100, 100, 100 + side, 140};
    EXPECT_EQ(IsCandidate(*ds, v, o), side >= 24) << "width " << side;
    v.tight = Box2D{100, 100, 140, 100 + side};
    EXPECT_EQ(IsCandidate(*ds, v, o), side >= 24) << "height " << side;
  }
  v.annotation = 1;  // an animal: not an audited class, never a candidate
  v.tight = Box2D{100, 100, 140, 140};
  EXPECT_FALSE(IsCandidate(*ds, v, o));
}

TEST_F(SelectionTest, PaddingIsTenPercentAndAtLeastEightPixels) {
  ViewOptions o;
  ASSERT_DOUBLE_EQ(o.pad_fraction, 0.10);
  ASSERT_DOUBLE_EQ(o.min_pad, 8);
  // 70 px wide: 7 < 8, so 8; 80 px: exactly 8 either way; 90 px: 9. Heights 200: 20.
  EXPECT_EQ(PaddedBox({100, 100, 170, 300}, 1600, 900, o), (Box2D{92, 80, 178, 320}));
  EXPECT_EQ(PaddedBox({100, 100, 180, 300}, 1600, 900, o), (Box2D{92, 80, 188, 320}));
  EXPECT_EQ(PaddedBox({100, 100, 190, 300}, 1600, 900, o), (Box2D{91, 80, 199, 320}));
  // Fractional edges round outwards, then the image clips.
  EXPECT_EQ(PaddedBox({100.5, 100.5, 170.5, 300.5}, 1600, 900, o), (Box2D{92, 80, 179, 321}));
  EXPECT_EQ(PaddedBox({3, 890, 1595, 899}, 1600, 900, o), (Box2D{0, 882, 1600, 900}));
}

}  // namespace
}  // namespace visa::nuscenes

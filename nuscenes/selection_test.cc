#include "nuscenes/selection.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <set>

#include "core/view_key.h"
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

  // A car over four frames at 40, 12, 20 and 30 m ahead: frame 1 is nearest but hidden behind
  // a truck. Returns the car's instance token; *first_sample (if given) the first sample.
  std::string AddCarTrackBehindATruck(std::string* first_sample) {
    std::string scene = b_.AddScene("scene-0001");
    std::string car = b_.AddInstance("vehicle.car");
    std::string wall = b_.AddInstance("vehicle.truck");
    const double xs[] = {40, 12, 20, 30};
    for (int i = 0; i < 4; ++i) {
      std::string s = b_.AddSample(scene, 1000 + i * 500000, ego_);
      if (i == 0 && first_sample) *first_sample = s;
      b_.AddAnnotation(s, car, Upright(xs[i], 0, 1.9, 4.5, 1.6), 30, "4");
      if (i == 1) b_.AddAnnotation(s, wall, Upright(6, 0, 2.5, 10, 4, M_PI / 2), 900, "4");
    }
    return car;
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
  const std::string car = AddCarTrackBehindATruck(nullptr);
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

// ---- Views: the same order, K deep, one per camera image.

BoxView View(int sample_data, double side, bool occluded, double ratio = 1) {
  BoxView v;
  v.sample_data = sample_data;
  v.tight = Box2D{0, 0, side, side};
  v.visibility_ratio = ratio;
  v.occluded = occluded;
  return v;
}

std::vector<int> Images(const ViewRanking& r) {
  std::vector<int> out;
  for (size_t i = 0; i < r.size(); ++i) out.push_back(r.at(i).sample_data);
  return out;
}

TEST(ViewRankingTest, UnoccludedFirstThenLargerVisibleAreaKDeep) {
  ViewRanking r(SelectMode::kBest, 3);
  r.Offer(View(0, 100, /*occluded=*/true));  // the largest, but occluded: last
  r.Offer(View(1, 40, false));
  r.Offer(View(2, 60, false, 0.5));  // visible area 1800 > 1600
  r.Offer(View(3, 30, false));       // fourth: dropped at K = 3
  r.Offer(View(4, 50, false));       // 2500: first
  EXPECT_EQ(Images(r), (std::vector<int>{4, 2, 1}));
  ViewRanking all(SelectMode::kBest, 8);  // K larger than the track: every view, in order
  for (int sd : {0, 1, 2, 3, 4}) {
    all.Offer(View(sd, std::vector<double>{100, 40, 60, 30, 50}[sd], sd == 0, sd == 2 ? 0.5 : 1));
  }
  EXPECT_EQ(Images(all), (std::vector<int>{4, 2, 1, 3, 0}));
  // Any K gives the first K of that order.
  for (int k = 1; k <= 5; ++k) {
    ViewRanking some(SelectMode::kBest, k);
    for (int sd : {0, 1, 2, 3, 4}) {
      some.Offer(
          View(sd, std::vector<double>{100, 40, 60, 30, 50}[sd], sd == 0, sd == 2 ? 0.5 : 1));
    }
    std::vector<int> want = Images(all);
    want.resize(static_cast<size_t>(k));
    EXPECT_EQ(Images(some), want) << "K = " << k;
  }
}

TEST(ViewRankingTest, ExactTiesKeepTheFirstOffered) {
  ViewRanking r(SelectMode::kBest, 3);
  r.Offer(View(7, 40, false));
  r.Offer(View(5, 40, false));
  r.Offer(View(9, 40, false));
  r.Offer(View(1, 40, false));  // ties the third: not better, not kept
  EXPECT_EQ(Images(r), (std::vector<int>{7, 5, 9}));
  ViewRanking one(SelectMode::kBest, 1);
  one.Offer(View(3, 40, true));
  one.Offer(View(2, 40, true));
  EXPECT_EQ(Images(one), (std::vector<int>{3}));
  // The ablations rank the same way by their own order.
  ViewRanking largest(SelectMode::kLargest, 2);
  largest.Offer(View(0, 30, false));
  largest.Offer(View(1, 90, true));
  largest.Offer(View(2, 30, false));
  EXPECT_EQ(Images(largest), (std::vector<int>{1, 0}));
  ViewRanking random(SelectMode::kRandom, 2);
  random.Offer(View(0, 30, false), 50);
  random.Offer(View(1, 30, false), 10);
  random.Offer(View(2, 30, false), 50);
  EXPECT_EQ(Images(random), (std::vector<int>{1, 0}));
}

TEST(ViewRankingTest, OneViewPerCameraImage) {
  ViewRanking r(SelectMode::kBest, 3);
  r.Offer(View(1, 40, false));
  r.Offer(View(2, 30, false));
  r.Offer(View(1, 20, false));  // a worse second view of image 1: ignored
  EXPECT_EQ(Images(r), (std::vector<int>{1, 2}));
  EXPECT_DOUBLE_EQ(r.at(0).tight.width(), 40);
  r.Offer(View(2, 50, false));  // a better view of image 2 replaces its first one
  EXPECT_EQ(Images(r), (std::vector<int>{2, 1}));
  EXPECT_DOUBLE_EQ(r.at(0).tight.width(), 50);
  EXPECT_EQ(r.size(), 2u);
}

TEST_F(SelectionTest, ViewsOfATrackCarryTheirRankAndTheInstanceKey) {
  std::string first_sample;
  const std::string car = AddCarTrackBehindATruck(&first_sample);
  const std::string bus = b_.AddInstance("vehicle.bus.rigid");
  b_.AddAnnotation(first_sample, bus, Upright(-20, 0, 2.9, 11, 3.4), 500, "4");  // one frame
  auto ds = Load();
  const std::vector<PlannedCrop> one = PlanCrops(*ds, SelectOptions());
  SelectOptions o;
  o.views = 8;
  o.priority = PriorityRule::kRareFirst;
  const std::vector<PlannedCrop> plan = PlanCrops(*ds, o);
  // The car: frames 2, 3, 0 (unoccluded, nearer first), then the occluded frame 1.
  std::vector<int> frames;
  for (int k = 0; k < 4; ++k) {
    const PlannedCrop* c = Find(plan, ViewKey(car, k));
    ASSERT_NE(c, nullptr) << k;
    EXPECT_EQ(c->record.view_rank, k);
    EXPECT_EQ(c->record.instance_key, k == 0 ? "" : car);
    EXPECT_EQ(c->record.instance_token, car);
    EXPECT_EQ(c->record.priority, 0);  // a car is not rare
    EXPECT_TRUE(CheckViewFields(c->record).ok()) << CheckViewFields(c->record).ToString();
    frames.push_back(c->record.frame_index);
  }
  EXPECT_EQ(frames, (std::vector<int>{2, 3, 0, 1}));
  EXPECT_EQ(Find(plan, ViewKey(car, 4)), nullptr);  // K larger than the track
  EXPECT_TRUE(Find(plan, ViewKey(car, 3))->record.occluded);
  // The bus is seen in one frame by one camera: one view; rare: priority 1.
  ASSERT_NE(Find(plan, bus), nullptr);
  EXPECT_EQ(Find(plan, ViewKey(bus, 1)), nullptr);
  EXPECT_EQ(Find(plan, bus)->record.priority, 1);
  // View 0 of any K is today's crop; views 0..K-1 are the first K of a larger K.
  ASSERT_EQ(one.size(), 3u);  // car, bus, the truck (seen in frame 1)
  for (const PlannedCrop& p : one) {
    const PlannedCrop* same = Find(plan, p.record.audit_key);
    ASSERT_NE(same, nullptr);
    CropRecord r = same->record;
    r.priority = 0;
    EXPECT_EQ(r, p.record);
  }
  SelectOptions two;
  two.views = 2;
  for (const PlannedCrop& p : PlanCrops(*ds, two)) {
    ASSERT_LT(p.record.view_rank, 2);
    const PlannedCrop* same = Find(plan, p.record.audit_key);
    ASSERT_NE(same, nullptr) << p.record.audit_key;
    EXPECT_EQ(same->record.frame_index, p.record.frame_index);
    EXPECT_EQ(same->record.camera, p.record.camera);
  }
  EXPECT_TRUE(std::is_sorted(plan.begin(), plan.end(), [](const auto& a, const auto& b) {
    return a.record.audit_key < b.record.audit_key;
  }));
}

TEST(PriorityRuleTest, RareFirstGivesThePapersRareClassesPriorityOne) {
  for (int i = 0; i < kNumObjectClasses; ++i) {
    const ObjectClass c = ObjectClassAt(i);
    EXPECT_EQ(CropPriority(c, PriorityRule::kRareFirst), IsRare(c) ? 1 : 0) << i;
    EXPECT_EQ(CropPriority(c, PriorityRule::kNone), 0);
  }
  EXPECT_EQ(CropPriority(std::nullopt, PriorityRule::kRareFirst), 0);
  EXPECT_EQ(CropPriority(ObjectClass::kTrailer, PriorityRule::kRareFirst), 1);
  EXPECT_EQ(CropPriority(ObjectClass::kCar, PriorityRule::kRareFirst), 0);
  EXPECT_EQ(*PriorityRuleFromName("rare-first"), PriorityRule::kRareFirst);
  EXPECT_EQ(*PriorityRuleFromName("none"), PriorityRule::kNone);
  StatusOr<PriorityRule> bad = PriorityRuleFromName("rare");
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.status().message().find("rare-first"), std::string::npos);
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

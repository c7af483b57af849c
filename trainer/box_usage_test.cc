// Every reason a box is not used by a loss, through the dense frame path and `visa loss`'s
// JSON engine, and the warnings built from them.
#include "trainer/box_usage.h"

#include <gtest/gtest.h>

#include <map>

#include "trainer/loss_json.h"
#include "trainer/test_util.h"
#include "trainer/visa_frame.h"

namespace visa::trainer {
namespace {

using C = ObjectClass;
using R = SkipReason;
using testing::MakeAudit;
using testing::SmallGrid;

// A car painted at voxels [2, 6] x [2, 6] x [1, 4] (centres -3.75 .. -1.75 in x and y), two
// car voxels at (15, 15, 2..3), everything else free.
struct CarScene : testing::SmallWorld {
  CarScene() {
    const GridSpec& g = SmallGrid();
    labels.assign(g.VoxelCount(), kOccupancyFree);
    for (int i = 2; i <= 6; ++i)
      for (int j = 2; j <= 6; ++j)
        for (int k = 1; k <= 4; ++k) labels[g.Flat(i, j, k)] = OccupancyLabel(C::kCar);
    labels[g.Flat(15, 15, 2)] = labels[g.Flat(15, 15, 3)] = OccupancyLabel(C::kCar);
    logits = testing::RandomLogits(static_cast<int>(g.VoxelCount()), 18, 5);
    frame.scene_token = "scene";
    frame.sample_token = "sample-1";
    frame.frame_index = 1;
  }
  void AddBox(const std::string& key, Eigen::Vector3d center, Eigen::Vector3d size) {
    frame.boxes.push_back({key, static_cast<int>(frame.boxes.size()), C::kCar,
                           OrientedBox{center, size, Eigen::Quaterniond::Identity()}});
  }
  void AddCarBox(const std::string& key) { AddBox(key, {-2.75, -2.75, 0.25}, {2.5, 2.5, 2}); }
  CanonicalAudit& Audit(const std::string& key, const std::string& sample = "sample-1") {
    return AddAudit(key, MakeAudit(C::kCar, 0.9, 0.8, {}, DefaultAttributeMatrix().Row(C::kCar)),
                    sample);
  }
  FrameResult Run(const VisaOptions& o = VisaOptions()) const {
    StatusOr<FrameResult> r = SmallWorld::Run(o);
    EXPECT_TRUE(r.ok()) << r.status().ToString();
    return *std::move(r);
  }
};

LossReasons All(R r) { return {r, r, r}; }

TEST(SkipReasonTest, NamesAreStableAndRoundTrip) {
  EXPECT_EQ(SkipReasonName(R::kLowConfidence), "q_below_tau_q");
  EXPECT_EQ(SkipReasonName(R::kFewVoxels), "few_voxels");
  for (int i = 0; i < kNumSkipReasons; ++i) {
    R r = static_cast<R>(i);
    EXPECT_EQ(SkipReasonFromName(SkipReasonName(r)), r);
    EXPECT_FALSE(SkipReasonText(r).empty());
  }
  EXPECT_EQ(SkipReasonFromName("nonsense"), std::nullopt);
  EXPECT_EQ(PrimaryReason({R::kLossOff, R::kFewVoxels, R::kUsed}), R::kUsed);
  EXPECT_EQ(PrimaryReason({R::kLossOff, R::kFewVoxels, R::kNoAudit}), R::kFewVoxels);
}

TEST(SkipReasonTest, AGroundedAuditedBoxIsUsedByEveryLoss) {
  CarScene s;
  s.AddCarBox("car");
  s.Audit("car");
  FrameResult r = s.Run();
  EXPECT_EQ(r.boxes[0].why, All(R::kUsed));
  EXPECT_EQ(r.usage.used, 1);
  EXPECT_GT(r.losses.total, 0);
}

TEST(SkipReasonTest, NoAuditAuditStatusAndOtherFrame) {
  CarScene s;
  s.AddCarBox("none");
  s.AddCarBox("invalid");
  s.Audit("invalid");
  s.bank["invalid"].status = AuditStatus::kInvalid;
  s.AddCarBox("elsewhere");
  s.Audit("elsewhere", "sample-9");
  VisaOptions o;
  o.track_broadcast = false;
  FrameResult r = s.Run(o);
  EXPECT_EQ(r.boxes[0].why, All(R::kNoAudit));
  EXPECT_EQ(r.boxes[1].why, All(R::kAuditStatus));
  EXPECT_EQ(r.boxes[2].why, All(R::kOtherFrame));
  EXPECT_EQ(r.usage.used, 0);
  EXPECT_EQ(r.losses.total, 0);
  EXPECT_EQ(r.usage.unused[static_cast<int>(R::kNoAudit)], 1);
}

TEST(SkipReasonTest, TheFiltersOfEachLoss) {
  CarScene s;
  s.AddCarBox("low-q");
  s.Audit("low-q").confidence = 0.1;
  s.AddCarBox("low-r");
  s.Audit("low-r").reliability = 0.1;
  s.AddCarBox("no-class");
  s.Audit("no-class").cls.reset();
  s.AddCarBox("no-r");
  s.Audit("no-r").reliability.reset();
  s.AddCarBox("no-attr");
  s.Audit("no-attr").attributes.reset();
  s.AddCarBox("empty-attr");
  s.Audit("empty-attr").attributes = std::array<bool, kNumAttributes>{};
  FrameResult r = s.Run();
  EXPECT_EQ(r.boxes[0].why, (LossReasons{R::kLowConfidence, R::kUsed, R::kUsed}));
  EXPECT_EQ(r.boxes[1].why, All(R::kLowReliability));
  EXPECT_EQ(r.boxes[2].why, (LossReasons{R::kNoClass, R::kUsed, R::kUsed}));
  EXPECT_EQ(r.boxes[3].why, All(R::kNoReliability));
  EXPECT_EQ(r.boxes[4].why, (LossReasons{R::kUsed, R::kNoAttributes, R::kNoAttributes}));
  EXPECT_EQ(r.boxes[5].why, (LossReasons{R::kUsed, R::kUsed, R::kEmptyAttributes}));
}

TEST(SkipReasonTest, GroundingOutsideTheGridNoClassVoxelAndFewVoxels) {
  CarScene s;
  s.AddBox("outside", {40, 40, 0}, {2, 2, 2});
  s.AddBox("free", {2.5, -2.5, 0}, {2, 2, 2});         // inside the grid, only free voxels
  s.AddBox("few", {2.75, 2.75, -0.5}, {0.5, 0.5, 1});  // the two car voxels
  for (const char* k : {"outside", "free", "few"}) s.Audit(k);
  FrameResult r = s.Run();
  EXPECT_EQ(r.boxes[0].why, All(R::kOutsideGrid));
  EXPECT_TRUE(r.boxes[0].outside_grid);
  EXPECT_EQ(r.boxes[1].why, All(R::kNoClassVoxels));
  EXPECT_FALSE(r.boxes[1].outside_grid);
  EXPECT_EQ(r.boxes[2].why, All(R::kFewVoxels));
  EXPECT_EQ(r.boxes[2].matched, 2);
  EXPECT_EQ(r.usage.outside_grid, 1);
}

TEST(SkipReasonTest, CappedAndLossOff) {
  CarScene s;
  s.AddCarBox("a");
  s.AddCarBox("b");
  s.Audit("a");
  s.Audit("b");
  VisaOptions o;
  o.max_instance_boxes = 1;
  o.use_graph = false;
  FrameResult r = s.Run(o);
  int capped = 0;
  for (const FrameBoxReport& b : r.boxes) {
    EXPECT_EQ(b.why[kGraphLoss], R::kLossOff);
    if (b.why[kTaxLoss] == R::kCapped) {
      ++capped;
      EXPECT_EQ(b.why[kAttrLoss], R::kCapped);
    }
  }
  EXPECT_EQ(capped, 1);
  EXPECT_EQ(r.usage.used, 1);
}

TEST(BoxUsageTest, ZeroLossWarningNamesTheMostCommonReason) {
  CarScene s;
  s.AddBox("free-1", {2.5, -2.5, 0}, {2, 2, 2});
  s.AddBox("free-2", {2.5, -2.5, 0}, {2, 2, 2});
  s.AddCarBox("none");
  s.Audit("free-1");
  s.Audit("free-2");
  FrameResult r = s.Run();
  std::string w = r.usage.ZeroLossWarning("small");
  EXPECT_NE(w.find("no VISA loss used any of the 3 boxes"), std::string::npos) << w;
  EXPECT_NE(w.find("no_class_voxels"), std::string::npos) << w;
  EXPECT_NE(w.find("2 of 3 boxes"), std::string::npos) << w;
  EXPECT_NE(w.find("small grid"), std::string::npos) << w;
  s.Audit("none");  // now one box is used: no warning
  EXPECT_EQ(s.Run().usage.ZeroLossWarning("small"), "");
  EXPECT_EQ(BoxUsage().ZeroLossWarning("small"), "");  // no box given: nothing to say
}

TEST(BoxUsageTest, MonitorWarnsOnZeroOutsideGridAndPersistentlyLowShare) {
  UsageMonitor m(SmallGrid(), /*every_calls=*/3, /*low_share=*/0.5);
  BoxUsage outside;
  for (int i = 0; i < 3; ++i) outside.AddBox(All(R::kOutsideGrid), true);
  outside.AddBox(All(R::kUsed), false);
  std::vector<std::string> w = m.Observe(outside);
  ASSERT_EQ(w.size(), 1u);
  EXPECT_NE(w[0].find("75% of the 4 boxes given lie outside the small grid"), std::string::npos)
      << w[0];
  EXPECT_NE(w[0].find("[-5, -5, -2] to [5, 5, 2] m, ego frame"), std::string::npos) << w[0];
  BoxUsage zero;
  zero.AddBox(All(R::kNoAudit), false);
  w = m.Observe(zero);
  ASSERT_EQ(w.size(), 1u);
  EXPECT_NE(w[0].find("no_audit"), std::string::npos);
  // Third call: 2 of 6 boxes used over the window (33% < 50%): the periodic warning.
  BoxUsage low;
  low.AddBox(All(R::kUsed), false);
  w = m.Observe(low);
  ASSERT_EQ(w.size(), 1u);
  EXPECT_NE(w[0].find("over the last 3 calls the VISA losses used 2 of 6 boxes"), std::string::npos)
      << w[0];
  EXPECT_NE(w[0].find("outside_grid"), std::string::npos) << w[0];
  // A healthy window says nothing.
  for (int i = 0; i < 3; ++i) EXPECT_TRUE(m.Observe(low).empty());
}

TEST(BoxUsageTest, LossJsonSaysWhyEachBoxWasNotUsed) {
  nlohmann::json attrs = nlohmann::json::object();
  for (int a = 0; a < kNumAttributes; ++a)
    attrs[std::string(AttributeKey(AttributeAt(a)))] = a == 0;
  nlohmann::json audit = {{"crop", {{"audit_key", "car"}}},
                          {"status", "valid"},
                          {"audit",
                           {{"nuScenes_class", "car"},
                            {"class_confidence", 0.9},
                            {"attributes", attrs},
                            {"visual_reliability", 0.05}}}};
  std::vector<double> row(18, 0.0);
  nlohmann::json in = {
      {"boxes",
       {{{"instance_token", "car"}, {"class", "car"}, {"logits", {row, row, row, row}}},
        {{"instance_token", "nobody"}, {"class", "car"}, {"logits", {row, row, row, row}}},
        {{"instance_token", "car"}, {"class", "car"}, {"logits", {row, row}}}}},
      {"audits", {audit}}};
  StatusOr<nlohmann::json> out = ComputeLossJson(in);
  ASSERT_TRUE(out.ok()) << out.status().ToString();
  const auto& b = (*out)["boxes"];
  EXPECT_EQ(b[0]["not_used"]["tax"], "r_below_tau_r");
  EXPECT_EQ(b[1]["not_used"]["graph"], "no_audit");
  EXPECT_EQ((*out)["usage"]["used"], 0);
  ASSERT_EQ((*out)["warnings"].size(), 1u);
  EXPECT_NE((*out)["warnings"][0].get<std::string>().find("r_below_tau_r"), std::string::npos);
  // Reliable now: box 0 is used, box 2 with two rows is not (min_voxels 4).
  in["audits"][0]["audit"]["visual_reliability"] = 0.9;
  out = ComputeLossJson(in);
  ASSERT_TRUE(out.ok());
  EXPECT_TRUE((*out)["boxes"][0]["not_used"].empty());
  EXPECT_EQ((*out)["boxes"][2]["not_used"]["attr"], "few_voxels");
  EXPECT_TRUE((*out)["warnings"].empty());
}

}  // namespace
}  // namespace visa::trainer

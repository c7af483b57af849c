#include "trainer/occupancy_metrics.h"

#include <gtest/gtest.h>

#include <cmath>

namespace visa::trainer {
namespace {

struct Pair {
  std::vector<uint8_t> gt = std::vector<uint8_t>(640000, kOccupancyFree);
  std::vector<uint8_t> pred = std::vector<uint8_t>(640000, kOccupancyFree);
  std::vector<uint8_t> mask = std::vector<uint8_t>(640000, 0);
  int64_t next = 0;
  // Puts `n` voxels with (gt, pred) at grid column (i, j), z = 0, 1, ...
  void Put(const GridSpec& g, int i, int j, int gt_label, int pred_label, int n, bool masked) {
    for (int k = 0; k < n; ++k) {
      int64_t v = g.Flat(i, j, static_cast<int>(next++ % 16));
      gt[v] = gt_label;
      pred[v] = pred_label;
      mask[v] = masked;
    }
  }
};

TEST(OccupancyMetricsTest, SurroundOccProtocolOnAKnownConfusion) {
  const GridSpec& g = SurroundOccGrid();
  Pair p;
  // Near the ego (voxel 100,100 is at (0.25, 0.25) m):
  p.Put(g, 100, 100, 4, 4, 3, true);   // car -> car
  p.Put(g, 100, 100, 4, 10, 1, true);  // car -> truck
  p.Put(g, 100, 100, 10, 4, 2, true);  // truck -> car
  p.Put(g, 101, 100, 0, 4, 5, true);   // noise: ignored
  p.Put(g, 102, 100, 17, 4, 1, true);  // free -> car
  // Far (x = 40 m): bus -> bus, bus -> free.
  p.Put(g, 180, 100, 3, 3, 4, true);
  p.Put(g, 181, 100, 3, 17, 4, true);
  OccupancyEvaluator e(Protocol::kSurroundOcc, g);
  ASSERT_TRUE(e.Add(p.gt, p.pred).ok());
  OccupancyMetrics m = e.Result();
  EXPECT_EQ(m.frames, 1);
  EXPECT_EQ(e.confusion().counts[0][4], 0);  // noise never counted
  // car: TP 3, FP 2 (truck) + 1 (free), FN 1 -> 3/7; truck: 0 / 3; bus: 4 / 8.
  EXPECT_NEAR(m.all.class_iou[4], 100.0 * 3 / 7, 1e-9);
  EXPECT_NEAR(m.all.class_iou[10], 0.0, 1e-12);
  EXPECT_NEAR(m.all.class_iou[3], 50.0, 1e-9);
  EXPECT_TRUE(std::isnan(m.all.class_iou[1]));
  EXPECT_NEAR(m.all.miou, (100.0 * 3 / 7 + 0 + 50) / 3, 1e-9);
  EXPECT_NEAR(m.all.object_miou, m.all.miou, 1e-9);
  EXPECT_NEAR(m.all.rare_miou, 50.0, 1e-9);  // bus only
  // Geometry: occupied gt 3+1+2+4+4 = 14, predicted occupied among them 10, free -> car 1.
  EXPECT_NEAR(m.all.iou, 100.0 * 10 / (10 + 1 + 4), 1e-9);
  // Near field: no bus.
  EXPECT_NEAR(m.near.class_iou[4], 100.0 * 3 / 7, 1e-9);
  EXPECT_TRUE(std::isnan(m.near.class_iou[3]));
  EXPECT_TRUE(std::isnan(m.near.rare_miou));
  // Accumulated over frames, not averaged: a second identical frame changes no ratio.
  ASSERT_TRUE(e.Add(p.gt, p.pred).ok());
  EXPECT_NEAR(e.Result().all.class_iou[4], 100.0 * 3 / 7, 1e-9);
  EXPECT_EQ(e.Result().all.voxels, 2 * m.all.voxels);
}

TEST(OccupancyMetricsTest, Occ3dProtocolCountsOnlyTheCameraMaskAndOthers) {
  const GridSpec& g = Occ3dGrid();
  Pair p;
  p.Put(g, 100, 100, 0, 0, 2, true);   // others -> others: counted under Occ3D
  p.Put(g, 100, 100, 0, 15, 2, true);  // others -> manmade
  p.Put(g, 100, 101, 8, 8, 3, true);   // cone -> cone
  p.Put(g, 100, 102, 8, 1, 6, false);  // outside the mask: ignored
  OccupancyEvaluator e(Protocol::kOcc3d, g);
  EXPECT_EQ(e.Add(p.gt, p.pred).code(), StatusCode::kInvalidArgument);  // mask required
  ASSERT_TRUE(e.Add(p.gt, p.pred, p.mask).ok());
  OccupancyMetrics m = e.Result();
  EXPECT_NEAR(m.all.class_iou[0], 50.0, 1e-9);
  EXPECT_NEAR(m.all.class_iou[15], 0.0, 1e-9);
  EXPECT_NEAR(m.all.class_iou[8], 100.0, 1e-9);
  EXPECT_TRUE(std::isnan(m.all.class_iou[1]));  // the unmasked cone -> barrier is not counted
  EXPECT_NEAR(m.all.miou, (50.0 + 0 + 100) / 3, 1e-9);
  EXPECT_EQ(m.all.voxels, 7);
  EXPECT_EQ(MiouClasses(Protocol::kOcc3d).size(), 17u);
  EXPECT_EQ(MiouClasses(Protocol::kSurroundOcc).size(), 16u);
}

TEST(OccupancyMetricsTest, RejectsBadInputAndFormatsTheTable) {
  OccupancyEvaluator e(Protocol::kSurroundOcc, SurroundOccGrid());
  std::vector<uint8_t> small(10, 1), gt(640000, 17), bad(640000, 17);
  EXPECT_EQ(e.Add(small, small).code(), StatusCode::kInvalidArgument);
  bad[7] = 18;
  EXPECT_EQ(e.Add(gt, bad).code(), StatusCode::kInvalidArgument);
  gt[3] = 4;
  std::vector<uint8_t> pred = gt;
  ASSERT_TRUE(e.Add(gt, pred).ok());
  std::string t = FormatMetricsTable(e.Result(), "baseline");
  EXPECT_NE(t.find("mIoU"), std::string::npos);
  EXPECT_NE(t.find("vegetation"), std::string::npos);
  EXPECT_NE(t.find("100.00"), std::string::npos);
  EXPECT_NE(t.find("baseline"), std::string::npos);
  EXPECT_NE(t.find("near field"), std::string::npos);
}

}  // namespace
}  // namespace visa::trainer

#include "trainer/occupancy_metrics.h"

#include <gtest/gtest.h>

#include <cmath>
#include <optional>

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

TEST(OccupancyMetricsTest, GaussianFormerProtocolOnAKnownConfusion) {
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
  OccupancyEvaluator e(Protocol::kGaussianFormer, g);
  ASSERT_TRUE(e.Add(p.gt, p.pred).ok());
  OccupancyMetrics m = e.Result();
  EXPECT_EQ(m.frames, 1);
  EXPECT_EQ(e.confusion().counts[0][4], 0);  // noise never counted
  // car: TP 3, FP 2 (truck) + 1 (free), FN 1 -> 3/7; truck: 0 / 3; bus: 4 / 8.
  EXPECT_NEAR(m.all.class_iou[4], 100.0 * 3 / 7, 1e-9);
  EXPECT_NEAR(m.all.class_iou[10], 0.0, 1e-12);
  EXPECT_NEAR(m.all.class_iou[3], 50.0, 1e-9);
  // GaussianFormer's MeanIoU: a class never in the ground truth counts as IoU 100. Of 1..16,
  // 13 classes are absent here.
  EXPECT_DOUBLE_EQ(m.all.class_iou[1], 100.0);
  EXPECT_NEAR(m.all.miou, (100.0 * 3 / 7 + 0 + 50 + 13 * 100) / 16, 1e-9);
  // Objects 1..10: barrier, bicycle, cv, moto, ped, cone, trailer absent (7 x 100).
  EXPECT_NEAR(m.all.object_miou, (100.0 * 3 / 7 + 0 + 50 + 7 * 100) / 10, 1e-9);
  EXPECT_NEAR(m.all.rare_miou, (50.0 + 5 * 100) / 6, 1e-9);  // bus 50, the rest absent
  // Geometry: occupied gt 3+1+2+4+4 = 14, predicted occupied among them 10, free -> car 1.
  EXPECT_NEAR(m.all.iou, 100.0 * 10 / (10 + 1 + 4), 1e-9);
  // Near field: no bus in the ground truth there, so it counts 100 too.
  EXPECT_NEAR(m.near.class_iou[4], 100.0 * 3 / 7, 1e-9);
  EXPECT_DOUBLE_EQ(m.near.class_iou[3], 100.0);
  EXPECT_DOUBLE_EQ(m.near.rare_miou, 100.0);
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
  EXPECT_EQ(MiouClasses(Protocol::kGaussianFormer).size(), 16u);
  EXPECT_EQ(MiouClasses(Protocol::kOccWorld).size(), 17u);
}

// One hand-made frame scored under the occworld, occ3d and gaussianformer protocols. Voxels (gt ->
// pred, mask_camera):
//   others -> others x2 (in mask), others -> car x1 (out of mask)
//   car -> car x4 (in), car -> free x2 (in), free -> car x1 (out)
//   barrier -> barrier x3 (out of mask: only the unmasked protocols see a barrier)
//   free -> bus x2 (in): bus predicted, never in the ground truth
// Every other voxel is free -> free and out of the mask.
struct ThreeProtocolFrame {
  Pair p;
  explicit ThreeProtocolFrame(const GridSpec& g) {
    p.Put(g, 100, 100, 0, 0, 2, true);
    p.Put(g, 100, 101, 0, 4, 1, false);
    p.Put(g, 100, 102, 4, 4, 4, true);
    p.Put(g, 100, 103, 4, 17, 2, true);
    p.Put(g, 100, 104, 17, 4, 1, false);
    p.Put(g, 100, 105, 1, 1, 3, false);
    p.Put(g, 100, 106, 17, 3, 2, true);
  }
};

TEST(OccupancyMetricsTest, OccWorldScoresEveryVoxelAndCountsAbsentClassesAsFull) {
  const GridSpec& g = Occ3dGrid();
  ThreeProtocolFrame f(g);
  OccupancyEvaluator e(Protocol::kOccWorld, g);
  ASSERT_TRUE(e.Add(f.p.gt, f.p.pred).ok());  // no mask needed
  OccupancyMetrics m = e.Result();
  EXPECT_EQ(m.all.voxels, 640000);  // every voxel of the grid
  // others: TP 2, FN 1 (-> car) -> 2/3. car: TP 4, FP 1 (others) + 1 (free), FN 2 -> 4/8.
  // barrier 3/3. bus: absent from the gt, predicted twice: OccWorld still counts 100.
  EXPECT_NEAR(m.all.class_iou[0], 100.0 * 2 / 3, 1e-9);
  EXPECT_NEAR(m.all.class_iou[4], 50.0, 1e-9);
  EXPECT_NEAR(m.all.class_iou[1], 100.0, 1e-9);
  EXPECT_DOUBLE_EQ(m.all.class_iou[3], 100.0);
  // mIoU over 0..16: 0, 1, 4 computed; the 14 others absent -> 100.
  EXPECT_NEAR(m.all.miou, (100.0 * 2 / 3 + 100 + 50 + 14 * 100) / 17, 1e-9);
  // Occupied: gt occupied 2+1+4+2+3 = 12, of which predicted occupied 2+1+4+3 = 10;
  // FP = free predicted occupied 1 + 2 = 3; FN 2.
  EXPECT_NEAR(m.all.iou, 100.0 * 10 / (10 + 3 + 2), 1e-9);
  EXPECT_EQ(m.spec.mask, EvalMask::kNone);
}

TEST(OccupancyMetricsTest, Occ3dMasksAndLeavesOutOnlyClassesAbsentFromBoth) {
  const GridSpec& g = Occ3dGrid();
  ThreeProtocolFrame f(g);
  OccupancyEvaluator e(Protocol::kOcc3d, g);
  ASSERT_TRUE(e.Add(f.p.gt, f.p.pred, f.p.mask).ok());
  OccupancyMetrics m = e.Result();
  EXPECT_EQ(m.all.voxels, 2 + 4 + 2 + 2);
  EXPECT_NEAR(m.all.class_iou[0], 100.0, 1e-9);          // the others -> car voxel is unmasked
  EXPECT_NEAR(m.all.class_iou[4], 100.0 * 4 / 6, 1e-9);  // TP 4, FN 2
  EXPECT_DOUBLE_EQ(m.all.class_iou[3], 0.0);             // predicted, never in the gt: 0
  EXPECT_TRUE(std::isnan(m.all.class_iou[1]));           // barrier only outside the mask
  EXPECT_NEAR(m.all.miou, (100.0 + 100.0 * 4 / 6 + 0) / 3, 1e-9);
  // Occupied: gt occupied 2 + 4 + 2 = 8, predicted occupied among them 6; FP 2 (free -> bus).
  EXPECT_NEAR(m.all.iou, 100.0 * 6 / (6 + 2 + 2), 1e-9);
}

TEST(OccupancyMetricsTest, GaussianFormerIgnoresNoiseAndCountsAbsentClassesAsFull) {
  const GridSpec& g = SurroundOccGrid();
  ThreeProtocolFrame f(g);
  OccupancyEvaluator e(Protocol::kGaussianFormer, g);
  ASSERT_TRUE(e.Add(f.p.gt, f.p.pred).ok());
  OccupancyMetrics m = e.Result();
  EXPECT_EQ(m.all.voxels, 640000 - 3);  // the three noise voxels
  // car: TP 4, FP 1 (free; the noise -> car voxel is not scored), FN 2 -> 4/7.
  EXPECT_NEAR(m.all.class_iou[4], 100.0 * 4 / 7, 1e-9);
  EXPECT_DOUBLE_EQ(m.all.class_iou[3], 100.0);  // bus: absent from the gt
  EXPECT_TRUE(std::isnan(m.all.class_iou[0]) || m.all.class_iou[0] == 100.0);  // not in mIoU
  // mIoU over 1..16: barrier 100 (3/3), car 4/7, the 14 others absent -> 100.
  EXPECT_NEAR(m.all.miou, (100.0 + 100.0 * 4 / 7 + 14 * 100) / 16, 1e-9);
  // Occupied: gt occupied car 6 + barrier 3 = 9, predicted occupied among them 7; FP 3.
  EXPECT_NEAR(m.all.iou, 100.0 * 7 / (7 + 3 + 2), 1e-9);
}

TEST(OccupancyMetricsTest, OverridesOfClassesMaskAndAbsentRule) {
  const GridSpec& g = Occ3dGrid();
  ThreeProtocolFrame f(g);
  EvalSpec spec = SpecFor(Protocol::kOcc3d);
  spec.miou_classes = *ParseClassList("1-16");
  OccupancyEvaluator e(spec, g);
  ASSERT_TRUE(e.Add(f.p.gt, f.p.pred, f.p.mask).ok());
  // Classes 1..16 present in gt or prediction and in the mask: car and bus.
  EXPECT_NEAR(e.Result().all.miou, (100.0 * 4 / 6 + 0) / 2, 1e-9);

  spec = SpecFor(Protocol::kOccWorld);
  spec.mask = EvalMask::kLidar;
  spec.absent = AbsentClass::kSkip;
  OccupancyEvaluator lidar(spec, g);
  EXPECT_EQ(lidar.Add(f.p.gt, f.p.pred).code(), StatusCode::kInvalidArgument);  // mask needed
  std::vector<uint8_t> lidar_mask(f.p.mask.size(), 0);
  for (size_t v = 0; v < lidar_mask.size(); ++v) lidar_mask[v] = f.p.gt[v] == 1;  // barrier only
  ASSERT_TRUE(lidar.Add(f.p.gt, f.p.pred, lidar_mask).ok());
  OccupancyMetrics m = lidar.Result();
  EXPECT_EQ(m.all.voxels, 3);
  EXPECT_NEAR(m.all.miou, 100.0, 1e-9);  // only the barrier is defined
  EXPECT_NE(m.spec.Describe().find("mask lidar"), std::string::npos);
}

// The voxel holding the column at horizontal (x, y) m, in the layer farthest from the origin in
// z (so that a distance that took z in would put it beyond 20 m).
Eigen::Vector3i FarLayerVoxel(const GridSpec& g, double x, double y) {
  std::optional<Eigen::Vector3i> v = g.VoxelOf({x, y, g.VoxelCenter(0, 0, 0).z()});
  EXPECT_TRUE(v.has_value()) << x << ", " << y;
  if (!v) return {0, 0, 0};
  const int top = g.dims.z() - 1;
  (*v)[2] = std::abs(g.VoxelCenter(0, 0, top).z()) > std::abs(g.VoxelCenter(0, 0, 0).z()) ? top : 0;
  return *v;
}

// Near-field membership is the horizontal distance from the grid origin, sqrt(x^2 + y^2) <= 20
// m, whatever the height: on each protocol's grid, one voxel per case with a class of its own.
TEST(OccupancyMetricsTest, TheNearFieldIsHorizontalOnEveryProtocolsGrid) {
  struct Case {
    const char* what;
    double x, y;
    int label;
    bool near;
  };
  const Case cases[] = {
      {"19.8 m along y, far in z", 0.1, 19.8, 4, true},         // car
      {"21 m along y", 0.1, 21.0, 3, false},                    // bus
      {"19.8 m along x, far in z", 19.8, 0.1, 10, true},        // truck
      {"21 m along x", 21.0, 0.1, 9, false},                    // trailer
      {"14.5 m along x and y (20.5 m)", 14.5, 14.5, 2, false},  // bicycle
  };
  for (Protocol protocol : {Protocol::kSurroundOcc, Protocol::kOcc3d, Protocol::kOccWorld}) {
    SCOPED_TRACE(std::string(ProtocolName(protocol)));
    const GridSpec& g = protocol == Protocol::kSurroundOcc ? SurroundOccGrid() : Occ3dGrid();
    const size_t n = static_cast<size_t>(g.VoxelCount());
    std::vector<uint8_t> labels(n, kOccupancyFree), mask(n, 1);
    int misjudged_by_xz = 0, misjudged_in_3d = 0;
    for (const Case& c : cases) {
      const Eigen::Vector3i v = FarLayerVoxel(g, c.x, c.y);
      const Eigen::Vector3d centre = g.VoxelCenter(v.x(), v.y(), v.z());
      ASSERT_EQ(std::hypot(centre.x(), centre.y()) <= 20, c.near) << c.what;
      misjudged_by_xz += (std::hypot(centre.x(), centre.z()) <= 20) != c.near;
      misjudged_in_3d += (centre.norm() <= 20) != c.near;
      labels[g.Flat(v.x(), v.y(), v.z())] = static_cast<uint8_t>(c.label);
    }
    // The grid tells the axes apart here: a distance from x and z, or one taking z in, would
    // decide otherwise for some case.
    ASSERT_GE(misjudged_by_xz, 2);
    ASSERT_GE(misjudged_in_3d, 2);
    OccupancyEvaluator e(protocol, g);
    ASSERT_TRUE(e.Add(labels, labels, mask).ok());
    for (const Case& c : cases) {
      EXPECT_EQ(e.confusion().counts[c.label][c.label], 1) << c.what;
      EXPECT_EQ(e.near_confusion().counts[c.label][c.label], c.near ? 1 : 0) << c.what;
    }
    // Every column within 20 m counts all its layers: the near field's voxel count is the
    // number of such columns times the layers.
    int64_t columns = 0;
    for (int i = 0; i < g.dims.x(); ++i)
      for (int j = 0; j < g.dims.y(); ++j) {
        const Eigen::Vector3d c = g.VoxelCenter(i, j, 0);
        columns += std::hypot(c.x(), c.y()) <= 20;
      }
    EXPECT_EQ(e.Result().near.voxels, columns * g.dims.z());
  }
}

TEST(OccupancyMetricsTest, ParsesClassLists) {
  EXPECT_EQ(*ParseClassList("1-16"),
            (std::vector<int>{1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16}));
  EXPECT_EQ(*ParseClassList("8, 0,2-4,3"), (std::vector<int>{0, 2, 3, 4, 8}));
  for (const char* bad : {"", "1-", "17", "4-2", "a", "1,,2", "-3", "100"}) {
    StatusOr<std::vector<int>> r = ParseClassList(bad);
    EXPECT_EQ(r.status().code(), StatusCode::kInvalidArgument) << bad;
  }
  EvalSpec s = SpecFor(Protocol::kGaussianFormer);
  EXPECT_EQ(s.Describe().substr(0, 20), "classes 1-16 (16), m");
}

TEST(OccupancyMetricsTest, RejectsBadInputAndFormatsTheTable) {
  OccupancyEvaluator e(Protocol::kGaussianFormer, SurroundOccGrid());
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

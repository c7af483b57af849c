#include "trainer/rollout.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>

#include "nuscenes/reader.h"
#include "sim/nuscenes_tables.h"
#include "trainer/nuscenes_frames.h"
#include "trainer/occupancy_metrics.h"

namespace visa::trainer {
namespace {

// A static world: one car block, x in [4, 8), y in [-2, 2), z in [-0.2, 1.4) (global metres),
// everything else free. Its boundaries sit between Occ3D voxel centres (0.2 + 0.4 n), so the
// labels of a frame are exact wherever the ego stands on the voxel lattice.
int WorldLabel(const Eigen::Vector3d& g) {
  const bool car =
      g.x() >= 4 && g.x() < 8 && g.y() >= -2 && g.y() < 2 && g.z() >= -0.2 && g.z() < 1.4;
  return car ? 4 : kOccupancyFree;
}

std::vector<uint8_t> LabelsSeenFrom(const nuscenes::Pose& grid_to_global) {
  const GridSpec& g = Occ3dGrid();
  std::vector<uint8_t> out(g.VoxelCount());
  for (int i = 0; i < g.dims.x(); ++i)
    for (int j = 0; j < g.dims.y(); ++j)
      for (int k = 0; k < g.dims.z(); ++k)
        out[g.Flat(i, j, k)] = WorldLabel(grid_to_global.ToParent(g.VoxelCenter(i, j, k)));
  return out;
}

nuscenes::Pose PoseAt(double x, double y, double yaw) {
  nuscenes::Pose p;
  p.translation = {x, y, 0};
  p.rotation = Eigen::Quaterniond(Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()));
  return p;
}

double CarIou(std::span<const uint8_t> gt, std::span<const uint8_t> pred,
              std::span<const uint8_t> scored = {}) {
  OccupancyEvaluator e(Protocol::kOccWorld, Occ3dGrid());
  EXPECT_TRUE(e.Add(gt, pred, {}, scored).ok());
  return e.Result().all.class_iou[4];
}

TEST(RolloutTest, IdentityKeepsEveryVoxel) {
  std::vector<uint8_t> pred = LabelsSeenFrom(PoseAt(0, 0, 0));
  WarpedGrid w = WarpToFrame(pred, Occ3dGrid(), RigidTransform{});
  EXPECT_EQ(w.labels, pred);
  EXPECT_EQ(w.scored_count, Occ3dGrid().VoxelCount());
}

TEST(RolloutTest, OneVoxelShiftPullsFromTheVoxelAhead) {
  // The ego moved one voxel (0.4 m) forward: what was at source voxel i + 1 is now at i.
  const GridSpec& g = Occ3dGrid();
  std::vector<uint8_t> pred(g.VoxelCount(), kOccupancyFree);
  pred[g.Flat(120, 100, 5)] = 4;
  RigidTransform t = TargetToSource(PoseAt(0.4, 0, 0), PoseAt(0, 0, 0));
  EXPECT_NEAR(t.translation.x(), 0.4, 1e-12);
  WarpedGrid w = WarpToFrame(pred, g, t);
  EXPECT_EQ(w.labels[g.Flat(119, 100, 5)], 4);
  EXPECT_EQ(w.labels[g.Flat(120, 100, 5)], kOccupancyFree);
  // The last column along x has no source (its centre maps past the grid): not scored.
  EXPECT_EQ(w.scored[g.Flat(199, 7, 3)], 0);
  EXPECT_EQ(w.scored[g.Flat(198, 7, 3)], 1);
  EXPECT_EQ(w.scored_count, g.VoxelCount() - 200 * 16);
}

TEST(RolloutTest, StaticWorldScoresFullAfterWarpingAndKnownLowerWithout) {
  const nuscenes::Pose t0 = PoseAt(0, 0, 0), t1 = PoseAt(0.8, 0, 0),
                       t2 = PoseAt(0.8, 0.4, M_PI / 2);
  std::vector<uint8_t> l0 = LabelsSeenFrom(t0), l1 = LabelsSeenFrom(t1), l2 = LabelsSeenFrom(t2);
  // Without warping, t0's (perfect) prediction against t1's labels: the 10-voxel-long car is
  // two voxels off, IoU 8 / 12.
  EXPECT_NEAR(CarIou(l1, l0), 100.0 * 8 / 12, 1e-9);
  WarpedGrid w01 = WarpToFrame(l0, Occ3dGrid(), TargetToSource(t1, t0));
  EXPECT_NEAR(CarIou(l1, w01.labels, w01.scored), 100.0, 1e-9);
  // A turn of 90 degrees and a sideways step: the lattice maps onto itself, still exact.
  WarpedGrid w02 = WarpToFrame(l0, Occ3dGrid(), TargetToSource(t2, t0));
  EXPECT_NEAR(CarIou(l2, w02.labels, w02.scored), 100.0, 1e-9);
  EXPECT_LT(CarIou(l2, l0), 50.0);
  // The wrong direction (source and target swapped) is caught.
  WarpedGrid wrong = WarpToFrame(l0, Occ3dGrid(), TargetToSource(t0, t1));
  EXPECT_LT(CarIou(l1, wrong.labels, wrong.scored), 50.0);
}

TEST(RolloutTest, PosesAndFutureSamplesFromTheTables) {
  std::string root =
      (std::filesystem::temp_directory_path() / ("visa_rollout_" + std::to_string(getpid())))
          .string();
  std::filesystem::remove_all(root);
  sim::TablesBuilder b(5);
  b.SetRig(sim::RealCameraRig(), sim::RealLidarPose());
  std::string scene = b.AddScene("scene-0001");
  b.AddSample(scene, 1000000, PoseAt(0, 0, 0));
  b.AddSample(scene, 1500000, PoseAt(0.8, 0, 0));
  b.AddSample(scene, 2000000, PoseAt(0.8, 0.4, M_PI / 2));
  ASSERT_TRUE(b.Write(root, "v1.0-mini").ok());
  auto ds = nuscenes::LoadDataset({root, "v1.0-mini"});
  ASSERT_TRUE(ds.ok()) << ds.status().message();
  const nuscenes::Dataset& d = **ds;
  const std::vector<int>& order = d.scene(0).samples;
  ASSERT_EQ(order.size(), 3u);
  EXPECT_EQ(SampleAfter(d, order[0], 1), order[1]);
  EXPECT_EQ(SampleAfter(d, order[0], 2), order[2]);
  EXPECT_EQ(SampleAfter(d, order[1], 2), -1);  // past the scene's end
  EXPECT_EQ(SampleAfter(d, order[2], 0), order[2]);
  StatusOr<nuscenes::Pose> ego = GridPoseAt(d, order[1], OccupancyFrame::kEgo);
  ASSERT_TRUE(ego.ok());
  EXPECT_NEAR(ego->translation.x(), 0.8, 1e-9);
  // The LIDAR_TOP grid frame adds the sensor's calibration.
  StatusOr<nuscenes::Pose> lidar = GridPoseAt(d, order[1], OccupancyFrame::kLidarTop);
  ASSERT_TRUE(lidar.ok());
  const nuscenes::Pose cal = sim::RealLidarPose();
  EXPECT_NEAR((lidar->translation - (cal.translation + Eigen::Vector3d(0.8, 0, 0))).norm(), 0,
              1e-6);
  EXPECT_EQ(GridPoseAt(d, 99, OccupancyFrame::kEgo).status().code(), StatusCode::kInvalidArgument);
  std::filesystem::remove_all(root);
}

}  // namespace
}  // namespace visa::trainer

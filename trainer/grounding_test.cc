#include "trainer/grounding.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <set>

namespace visa::trainer {
namespace {

using C = ObjectClass;

// All voxels free, then painted.
struct Scene {
  const GridSpec& grid = Occ3dGrid();
  std::vector<uint8_t> labels = std::vector<uint8_t>(Occ3dGrid().VoxelCount(), kOccupancyFree);
  void Paint(int i, int j, int k, int label) { labels[grid.Flat(i, j, k)] = label; }
  void PaintBlock(Eigen::Vector3i lo, Eigen::Vector3i hi, int label) {
    for (int i = lo.x(); i <= hi.x(); ++i)
      for (int j = lo.y(); j <= hi.y(); ++j)
        for (int k = lo.z(); k <= hi.z(); ++k) Paint(i, j, k, label);
  }
};

OrientedBox BoxAt(const GridSpec& g, int i, int j, int k, Eigen::Vector3d wlh, double yaw = 0) {
  return {g.VoxelCenter(i, j, k), wlh,
          Eigen::Quaterniond(Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()))};
}

// Every voxel of the grid tested, independently of the bounding range.
std::vector<int64_t> BruteForce(const Scene& s, const OrientedBox& box, int label) {
  std::vector<int64_t> out;
  OrientedBox big = box.Scaled(1.05);
  const auto& g = s.grid;
  for (int i = 0; i < g.dims.x(); ++i)
    for (int j = 0; j < g.dims.y(); ++j)
      for (int k = 0; k < g.dims.z(); ++k)
        if (s.labels[g.Flat(i, j, k)] == label && big.Contains(g.VoxelCenter(i, j, k)))
          out.push_back(g.Flat(i, j, k));
  return out;
}

TEST(GroundingTest, AxisAlignedBoxMatchesItsVoxelsOfItsClass) {
  Scene s;
  s.PaintBlock({90, 90, 3}, {110, 110, 8}, OccupancyLabel(C::kCar));
  // 1.2 m cube centered on a voxel: centers at -0.4, 0, +0.4 on each axis (half 0.63 after 1.05).
  GroundedBox g = GroundBox(s.grid, s.labels, BoxAt(s.grid, 100, 100, 5, {1.2, 1.2, 1.2}), C::kCar,
                            VisaOptions(), 1);
  ASSERT_TRUE(g.grounded);
  EXPECT_EQ(g.matched, 27);
  EXPECT_EQ(g.n_inst, 27);
  EXPECT_EQ(g.n_graph, 27);
  EXPECT_TRUE(std::is_sorted(g.voxels.begin(), g.voxels.end()));
  EXPECT_EQ(g.voxels.front(), s.grid.Flat(99, 99, 4));
  EXPECT_EQ(g.visited, 27);  // only the bounding range
  // Enlargement matters: without it a 0.79 m cube (half 0.395) holds only its center voxel;
  // enlarged by 1.05 (half 0.415) it reaches the centers 0.4 m away: 3 x 3 x 3.
  VisaOptions no_scale;
  no_scale.box_scale = 1.0;
  no_scale.min_voxels = 1;
  EXPECT_EQ(GroundBox(s.grid, s.labels, BoxAt(s.grid, 100, 100, 5, {0.79, 0.79, 0.79}), C::kCar,
                      no_scale, 1)
                .matched,
            1);
  VisaOptions one;
  one.min_voxels = 1;
  EXPECT_EQ(
      GroundBox(s.grid, s.labels, BoxAt(s.grid, 100, 100, 5, {0.79, 0.79, 0.79}), C::kCar, one, 1)
          .matched,
      27);
}

TEST(GroundingTest, RotatedBoxFollowsItsHeading) {
  Scene s;
  s.PaintBlock({80, 80, 0}, {120, 120, 10}, OccupancyLabel(C::kBus));
  // A thin 2.0 m x 0.38 m box: 5 voxels along its length, 1 across.
  VisaOptions o;
  GroundedBox along_x =
      GroundBox(s.grid, s.labels, BoxAt(s.grid, 100, 100, 5, {0.38, 2.0, 0.38}, 0), C::kBus, o, 1);
  ASSERT_EQ(along_x.matched, 5);
  for (int n = 0; n < 5; ++n) EXPECT_EQ(along_x.voxels[n], s.grid.Flat(98 + n, 100, 5));
  GroundedBox along_y = GroundBox(
      s.grid, s.labels, BoxAt(s.grid, 100, 100, 5, {0.38, 2.0, 0.38}, M_PI / 2), C::kBus, o, 1);
  ASSERT_EQ(along_y.matched, 5);
  for (int n = 0; n < 5; ++n) EXPECT_EQ(along_y.voxels[n], s.grid.Flat(100, 98 + n, 5));
  // An oblique box agrees with a test of every voxel in the grid, visiting far fewer.
  OrientedBox oblique{{0.13, -0.27, 1.1},
                      {1.9, 4.6, 1.7},
                      Eigen::Quaterniond(Eigen::AngleAxisd(0.61, Eigen::Vector3d::UnitZ()))};
  GroundedBox g = GroundBox(s.grid, s.labels, oblique, C::kBus, o, 1);
  std::vector<int64_t> expect = BruteForce(s, oblique, OccupancyLabel(C::kBus));
  ASSERT_GT(expect.size(), 100u);
  EXPECT_EQ(g.voxels, expect);
  EXPECT_LT(g.visited, 4 * static_cast<int64_t>(expect.size()));
}

TEST(GroundingTest, OverlappingObjectAndLabelFilterModes) {
  Scene s;
  s.PaintBlock({95, 95, 3}, {105, 105, 7}, OccupancyLabel(C::kTruck));
  // A pedestrian standing inside the truck's box, and road below.
  s.PaintBlock({100, 100, 3}, {100, 101, 7}, OccupancyLabel(C::kPedestrian));
  s.PaintBlock({95, 95, 2}, {105, 105, 2}, 11);
  OrientedBox box = BoxAt(s.grid, 100, 100, 4, {2.0, 2.0, 2.0});  // 5x5x5 voxel centers
  VisaOptions o;
  GroundedBox same = GroundBox(s.grid, s.labels, box, C::kTruck, o, 1);
  // 5 x 5 x 5 = 125 in the box; z 2 is road (25), pedestrian cells at z 3..6 (2 x 4 = 8).
  EXPECT_EQ(same.matched, 125 - 25 - 8);
  for (int64_t v : same.voxels) EXPECT_EQ(s.labels[v], OccupancyLabel(C::kTruck));
  o.label_filter = LabelFilter::kOccupied;
  EXPECT_EQ(GroundBox(s.grid, s.labels, box, C::kTruck, o, 1).matched, 125);
  s.PaintBlock({98, 98, 6}, {102, 102, 6}, kOccupancyFree);  // the top layer is free
  EXPECT_EQ(GroundBox(s.grid, s.labels, box, C::kTruck, o, 1).matched, 100);
  o.label_filter = LabelFilter::kNone;
  EXPECT_EQ(GroundBox(s.grid, s.labels, box, C::kTruck, o, 1).matched, 125);
  // The pedestrian's own box grounds only on its voxels.
  GroundedBox ped = GroundBox(s.grid, s.labels, BoxAt(s.grid, 100, 100, 4, {1.0, 1.0, 2.0}),
                              C::kPedestrian, VisaOptions(), 1);
  EXPECT_EQ(ped.matched, 2 * 3);  // x 100, y 100..101, z 3..5 (z 6 was cleared above)
}

TEST(GroundingTest, FewerThanFourVoxelsIsNotGrounded) {
  Scene s;
  s.Paint(100, 100, 5, OccupancyLabel(C::kTrafficCone));
  s.Paint(100, 100, 6, OccupancyLabel(C::kTrafficCone));
  s.Paint(100, 101, 5, OccupancyLabel(C::kTrafficCone));
  OrientedBox box = BoxAt(s.grid, 100, 100, 5, {1.2, 1.2, 1.2});
  GroundedBox g = GroundBox(s.grid, s.labels, box, C::kTrafficCone, VisaOptions(), 1);
  EXPECT_FALSE(g.grounded);
  EXPECT_EQ(g.matched, 3);
  EXPECT_TRUE(g.voxels.empty());
  s.Paint(101, 100, 5, OccupancyLabel(C::kTrafficCone));
  EXPECT_TRUE(GroundBox(s.grid, s.labels, box, C::kTrafficCone, VisaOptions(), 1).grounded);
}

TEST(GroundingTest, BoxesOutsideOrAcrossTheGridEdge) {
  Scene s;
  s.PaintBlock({0, 0, 0}, {3, 3, 3}, OccupancyLabel(C::kCar));
  EXPECT_EQ(
      GroundBox(s.grid, s.labels, {{-60, 0, 0}, {2, 4, 2}, {}}, C::kCar, VisaOptions(), 1).visited,
      0);
  GroundedBox edge =
      GroundBox(s.grid, s.labels, {{-40, -40, -1}, {2, 2, 2}, {}}, C::kCar, VisaOptions(), 1);
  EXPECT_EQ(edge.matched, 3 * 3 * 3);  // centers -39.8, -39.4, -39.0 within 1.05
  // Wrong label count is rejected rather than read out of bounds.
  std::vector<uint8_t> short_labels(10, 4);
  EXPECT_FALSE(
      GroundBox(s.grid, short_labels, {{0, 0, 0}, {2, 2, 2}, {}}, C::kCar, VisaOptions(), 1)
          .grounded);
  // NaN boxes visit nothing.
  EXPECT_EQ(
      GroundBox(s.grid, s.labels, {{NAN, 0, 0}, {2, 2, 2}, {}}, C::kCar, VisaOptions(), 1).visited,
      0);
}

TEST(GroundingTest, VoxelCapsSampleDeterministically) {
  Scene s;
  s.PaintBlock({0, 0, 0}, {199, 199, 15}, OccupancyLabel(C::kBus));
  OrientedBox big{{0, 0, 2}, {12, 12, 6}, Eigen::Quaterniond::Identity()};  // ~30 x 30 x 15 voxels
  VisaOptions o;
  GroundedBox a = GroundBox(s.grid, s.labels, big, C::kBus, o, 42);
  ASSERT_GT(a.matched, 4096);
  EXPECT_EQ(a.n_inst, 4096);
  EXPECT_EQ(a.n_graph, 2048);
  EXPECT_EQ(a.voxels.size(), 4096u);
  std::set<int64_t> unique(a.voxels.begin(), a.voxels.end());
  EXPECT_EQ(unique.size(), 4096u);
  std::vector<int64_t> all = BruteForce(s, big, OccupancyLabel(C::kBus));
  for (int64_t v : a.voxels) EXPECT_TRUE(std::binary_search(all.begin(), all.end(), v));
  EXPECT_EQ(GroundBox(s.grid, s.labels, big, C::kBus, o, 42).voxels, a.voxels);
  EXPECT_NE(GroundBox(s.grid, s.labels, big, C::kBus, o, 43).voxels, a.voxels);
  // Spread over the box, not the first voxels in index order.
  EXPECT_GT(*std::max_element(a.voxels.begin(), a.voxels.begin() + 2048), all[all.size() / 2]);
  // Between the caps: every voxel kept, a random graph prefix.
  std::vector<int> rows = [&] {
    int ni, ng;
    return SampleRows(3000, o, 5, &ni, &ng);
  }();
  EXPECT_EQ(rows.size(), 3000u);
  std::vector<int> sorted = rows;
  std::sort(sorted.begin(), sorted.end());
  for (int i = 0; i < 3000; ++i) EXPECT_EQ(sorted[i], i);
}

TEST(GroundingTest, JitterMovesBoxesOnlyWhenAsked) {
  OrientedBox b{{5, 6, 1}, {2, 4.5, 1.6}, Eigen::Quaterniond::Identity()};
  VisaOptions o;
  OrientedBox j1 = JitterBox(b, o, 9), j2 = JitterBox(b, o, 9), j3 = JitterBox(b, o, 10);
  EXPECT_TRUE(j1.center.isApprox(j2.center));
  EXPECT_FALSE(j1.center.isApprox(j3.center));
  EXPECT_LT((j1.center - b.center).norm(), 2.0);
  EXPECT_FALSE(j1.size.isApprox(b.size));
  o.jitter_translation_m = o.jitter_yaw_rad = o.jitter_scale = 0;
  OrientedBox z = JitterBox(b, o, 9);
  EXPECT_TRUE(z.center.isApprox(b.center));
  EXPECT_TRUE(z.size.isApprox(b.size));
  EXPECT_TRUE(z.rotation.isApprox(b.rotation));
}

}  // namespace
}  // namespace visa::trainer

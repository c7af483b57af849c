#include "trainer/grid.h"

#include <gtest/gtest.h>

namespace visa::trainer {
namespace {

TEST(GridTest, GridsSpanTheirDocumentedRanges) {
  for (const GridSpec* g : {&Occ3dGrid(), &SurroundOccGrid()}) {
    Eigen::Vector3d max = g->min + g->dims.cast<double>().cwiseProduct(g->voxel_size);
    if (g == &Occ3dGrid()) {
      EXPECT_TRUE(max.isApprox(Eigen::Vector3d(40, 40, 5.4))) << max.transpose();
    } else {
      EXPECT_TRUE(max.isApprox(Eigen::Vector3d(50, 50, 3))) << max.transpose();
    }
    EXPECT_EQ(g->VoxelCount(), 640000);
  }
}

TEST(GridTest, CentersAndLookupAgree) {
  const GridSpec& g = Occ3dGrid();
  EXPECT_TRUE(g.VoxelCenter(0, 0, 0).isApprox(Eigen::Vector3d(-39.8, -39.8, -0.8)));
  EXPECT_EQ(*g.VoxelOf(g.VoxelCenter(17, 123, 5)), Eigen::Vector3i(17, 123, 5));
  EXPECT_FALSE(g.VoxelOf(Eigen::Vector3d(40.01, 0, 0)).has_value());
  EXPECT_FALSE(g.VoxelOf(Eigen::Vector3d(0, 0, -1.2)).has_value());
  EXPECT_EQ(g.Flat(1, 0, 0), 200 * 16);
  EXPECT_EQ(g.Flat(0, 1, 2), 18);
}

}  // namespace
}  // namespace visa::trainer

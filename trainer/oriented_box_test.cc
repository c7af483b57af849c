#include "trainer/oriented_box.h"

#include <gtest/gtest.h>

#include <cmath>

namespace visa::trainer {
namespace {

OrientedBox Yawed(Eigen::Vector3d c, Eigen::Vector3d wlh, double yaw) {
  return {c, wlh, Eigen::Quaterniond(Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()))};
}

TEST(OrientedBoxTest, LengthRunsAlongTheHeading) {
  OrientedBox b = Yawed({0, 0, 0}, {1, 4, 2}, 0);  // w 1, l 4, h 2
  EXPECT_TRUE(b.Contains({1.9, 0, 0}));
  EXPECT_FALSE(b.Contains({0, 1.9, 0}));
  EXPECT_TRUE(b.Contains({2.0, 0.5, 1.0}));  // faces are inside
  OrientedBox r = Yawed({0, 0, 0}, {1, 4, 2}, M_PI / 2);
  EXPECT_FALSE(r.Contains({1.9, 0, 0}));
  EXPECT_TRUE(r.Contains({0, 1.9, 0}));
}

TEST(OrientedBoxTest, CornersFollowTheDevkitOrder) {
  OrientedBox b = Yawed({10, 0, 1}, {2, 4, 2}, 0);
  auto c = b.Corners();
  EXPECT_TRUE(c[0].isApprox(Eigen::Vector3d(12, 1, 2)));
  EXPECT_TRUE(c[1].isApprox(Eigen::Vector3d(12, -1, 2)));
  EXPECT_TRUE(c[2].isApprox(Eigen::Vector3d(12, -1, 0)));
  EXPECT_TRUE(c[7].isApprox(Eigen::Vector3d(8, 1, 0)));
}

TEST(OrientedBoxTest, BoundsCoverTheRotatedCorners) {
  OrientedBox b = Yawed({1, 2, 3}, {1, 3, 1.5}, 0.7);
  Eigen::Vector3d lo, hi;
  b.Bounds(&lo, &hi);
  Eigen::Vector3d clo = Eigen::Vector3d::Constant(1e9), chi = -clo;
  for (const auto& p : b.Corners()) {
    clo = clo.cwiseMin(p);
    chi = chi.cwiseMax(p);
  }
  EXPECT_TRUE(lo.isApprox(clo, 1e-12));
  EXPECT_TRUE(hi.isApprox(chi, 1e-12));
  EXPECT_TRUE(b.Scaled(1.05).size.isApprox(Eigen::Vector3d(1.05, 3.15, 1.575)));
}

}  // namespace
}  // namespace visa::trainer

#include "nuscenes/geometry.h"

#include <gtest/gtest.h>

#include <cmath>

namespace visa::nuscenes {
namespace {

Eigen::Matrix3d K() {
  Eigen::Matrix3d k;
  k << 1000, 0, 800, 0, 1000, 450, 0, 0, 1;
  return k;
}

// A box straight ahead of a camera (camera frame: x right, y down, z forward), upright in the
// camera's sense: box z (up) = -camera y.
Box3D BoxAhead(double x, double y, double z, double w, double l, double h) {
  Box3D b;
  b.center = {x, y, z};
  b.size = {w, l, h};
  // box x (length) -> camera z, box y (width, left) -> camera -x, box z (up) -> camera -y
  Eigen::Matrix3d r;
  r.col(0) = Eigen::Vector3d(0, 0, 1);
  r.col(1) = Eigen::Vector3d(-1, 0, 0);
  r.col(2) = Eigen::Vector3d(0, -1, 0);
  b.orientation = Eigen::Quaterniond(r);
  return b;
}

TEST(Geometry, CornersInDevkitOrder) {
  Box3D b;
  b.center = {10, 20, 1};
  b.size = {2, 4, 1.5};  // w, l, h
  auto c = BoxCorners(b);
  EXPECT_TRUE(c[0].isApprox(Eigen::Vector3d(12, 21, 1.75)));  // front left top
  EXPECT_TRUE(c[1].isApprox(Eigen::Vector3d(12, 19, 1.75)));  // front right top
  EXPECT_TRUE(c[2].isApprox(Eigen::Vector3d(12, 19, 0.25)));  // front right bottom
  EXPECT_TRUE(c[3].isApprox(Eigen::Vector3d(12, 21, 0.25)));  // front left bottom
  EXPECT_TRUE(c[4].isApprox(Eigen::Vector3d(8, 21, 1.75)));   // rear left top
  EXPECT_TRUE(c[6].isApprox(Eigen::Vector3d(8, 19, 0.25)));
  // Heading 90 degrees: the front now faces +y.
  b.orientation = Eigen::Quaterniond(Eigen::AngleAxisd(M_PI / 2, Eigen::Vector3d::UnitZ()));
  c = BoxCorners(b);
  EXPECT_TRUE(c[0].isApprox(Eigen::Vector3d(9, 22, 1.75)));
}

TEST(Geometry, ToFrameMatchesTheDevkitFormulas) {
  Pose ego;
  ego.rotation = Eigen::Quaterniond(Eigen::AngleAxisd(0.7, Eigen::Vector3d::UnitZ()));
  ego.translation = {100, -50, 0};
  Box3D g;
  g.center = {105, -48, 1};
  g.orientation = Eigen::Quaterniond(Eigen::AngleAxisd(1.1, Eigen::Vector3d::UnitZ()));
  Box3D e = ToFrame(g, ego);
  Eigen::Vector3d expect =
      ego.rotation.toRotationMatrix().transpose() * (g.center - ego.translation);
  EXPECT_TRUE(e.center.isApprox(expect));
  EXPECT_NEAR(e.orientation.angularDistance(
                  Eigen::Quaterniond(Eigen::AngleAxisd(0.4, Eigen::Vector3d::UnitZ()))),
              0, 1e-12);
  Box3D back = FromFrame(e, ego);
  EXPECT_TRUE(back.center.isApprox(g.center));
  EXPECT_NEAR(back.orientation.angularDistance(g.orientation), 0, 1e-12);
}

TEST(Geometry, PointInBoxIsTheDevkitTest) {
  Box3D b;
  b.size = {2, 4, 2};
  b.orientation = Eigen::Quaterniond(Eigen::AngleAxisd(M_PI / 2, Eigen::Vector3d::UnitZ()));
  EXPECT_TRUE(PointInBox(b, {0, 1.9, 0}));   // along the length, now y
  EXPECT_FALSE(PointInBox(b, {1.9, 0, 0}));  // across the width, now x
  EXPECT_TRUE(PointInBox(b, {0.99, 0, 0.99}));
  EXPECT_FALSE(PointInBox(b, {0, 0, 1.01}));
}

TEST(Geometry, BoxAheadProjectsAroundTheCenter) {
  CameraView v = ProjectBox(BoxAhead(0, 0, 20, 2, 4, 2), K(), 1600, 900);
  ASSERT_TRUE(v.tight.has_value());
  EXPECT_EQ(v.visible_corners, 8);
  EXPECT_DOUBLE_EQ(v.depth, 20);
  // Nearest face at depth 18, half size 1 m: 1000 / 18 = 55.6 px each side of the centre.
  EXPECT_NEAR(v.tight->x0, 800 - 1000.0 / 18, 1e-9);
  EXPECT_NEAR(v.tight->x1, 800 + 1000.0 / 18, 1e-9);
  EXPECT_NEAR(v.tight->y0, 450 - 1000.0 / 18, 1e-9);
}

TEST(Geometry, BoxBehindTheCameraHasNoTightBox) {
  CameraView v = ProjectBox(BoxAhead(0, 0, -10, 2, 4, 2), K(), 1600, 900);
  EXPECT_FALSE(v.tight.has_value());
  EXPECT_EQ(v.visible_corners, 0);
}

TEST(Geometry, BoxStraddlingTheEdgeIsCutByTheImage) {
  // Centre projects to u = 800 + 1000 * 8.5 / 10 = 1650 > 1600: part of the box is outside.
  CameraView v = ProjectBox(BoxAhead(8.5, 0, 10, 2, 2, 2), K(), 1600, 900);
  ASSERT_TRUE(v.tight.has_value());
  EXPECT_DOUBLE_EQ(v.tight->x1, 1600);
  EXPECT_LT(v.tight->x0, 1600);
  EXPECT_NEAR(v.tight->x0, 800 + 1000 * 7.5 / 11, 1e-9);  // left edge at the far face
  EXPECT_GE(v.visible_corners, 2);
  EXPECT_LT(v.visible_corners, 8);
}

TEST(Geometry, BoxStraddlingTheCameraPlaneUsesOnlyCornersInFront) {
  // Half the box is behind the camera: only the corners with depth > 0 make the hull (a
  // naive projection of the corners behind would flip them across the image).
  CameraView v = ProjectBox(BoxAhead(0, 0, 0.5, 2, 4, 2), K(), 1600, 900);
  ASSERT_TRUE(v.tight.has_value());
  EXPECT_EQ(v.visible_corners, 4);  // the front face, 2.5 m away
  EXPECT_DOUBLE_EQ(v.tight->x0, 400);
  EXPECT_DOUBLE_EQ(v.tight->x1, 1200);
  EXPECT_DOUBLE_EQ(v.tight->y0, 50);
  EXPECT_DOUBLE_EQ(v.tight->y1, 850);
}

TEST(Geometry, ACornerInTheImageCountsAsVisibleOnlyBeyondOneMetre) {
  // Near face 0.95 m or 1.05 m away, far face 2 m further; every corner projects inside the
  // image (0.3 m off the axis at 0.95 m is 316 px). Corners nearer than 1 m are not counted.
  CameraView nearer = ProjectBox(BoxAhead(0, 0, 1.95, 0.6, 2, 0.6), K(), 1600, 900);
  ASSERT_TRUE(nearer.tight.has_value());
  EXPECT_EQ(nearer.visible_corners, 4);  // the far face only
  CameraView beyond = ProjectBox(BoxAhead(0, 0, 2.05, 0.6, 2, 0.6), K(), 1600, 900);
  ASSERT_TRUE(beyond.tight.has_value());
  EXPECT_EQ(beyond.visible_corners, 8);
}

TEST(Geometry, TinyFarBoxIsSmall) {
  CameraView v = ProjectBox(BoxAhead(0, 0, 200, 0.4, 0.4, 1), K(), 1600, 900);
  ASSERT_TRUE(v.tight.has_value());
  EXPECT_LT(v.tight->width(), 3);
  EXPECT_LT(v.tight->height(), 6);
  EXPECT_EQ(v.visible_corners, 8);
}

TEST(Geometry, BoxEntirelyOutsideTheImageHasNoTightBox) {
  CameraView v = ProjectBox(BoxAhead(30, 0, 10, 2, 2, 2), K(), 1600, 900);
  EXPECT_FALSE(v.tight.has_value());
}

}  // namespace
}  // namespace visa::nuscenes

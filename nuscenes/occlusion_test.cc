#include "nuscenes/occlusion.h"

#include <gtest/gtest.h>

namespace visa::nuscenes {
namespace {

TEST(Occlusion, UnionAreaIsExact) {
  Box2D clip{0, 0, 10, 10};
  EXPECT_DOUBLE_EQ(UnionAreaWithin(clip, {}), 0);
  EXPECT_DOUBLE_EQ(UnionAreaWithin(clip, {{-5, -5, 5, 5}}), 25);
  // Two overlapping squares: 25 + 25 - 4 (the overlap is [3,5]x[3,5]).
  EXPECT_DOUBLE_EQ(UnionAreaWithin(clip, {{0, 0, 5, 5}, {3, 3, 8, 8}}), 25 + 25 - 4);
  // A cross: the centre is counted once.
  EXPECT_DOUBLE_EQ(UnionAreaWithin(clip, {{4, 0, 6, 10}, {0, 4, 10, 6}}), 20 + 20 - 4);
  // Disjoint thin slivers and a rectangle inside another.
  EXPECT_DOUBLE_EQ(UnionAreaWithin(clip, {{0, 0, 1, 10}, {9, 0, 10, 10}, {9.2, 1, 9.8, 2}}), 20);
  // Fractional coordinates.
  EXPECT_NEAR(UnionAreaWithin(clip, {{0.5, 0.25, 1.5, 1.25}, {1.0, 0.75, 2.0, 1.75}}), 1 + 1 - 0.25,
              1e-12);
}

TEST(Occlusion, NearerBoxesHideFartherOnes) {
  // 0: near, left half of 1. 1: far. 2: farthest, fully inside 0.
  std::vector<Box2D> boxes = {{0, 0, 50, 100}, {0, 0, 100, 100}, {10, 10, 20, 20}};
  std::vector<double> depth = {5, 10, 20};
  std::vector<double> r = VisibleRatios(boxes, depth);
  EXPECT_DOUBLE_EQ(r[0], 1.0);
  EXPECT_DOUBLE_EQ(r[1], 0.5);
  EXPECT_DOUBLE_EQ(r[2], 0.0);  // fully covered
}

TEST(Occlusion, FartherBoxesDoNotHideNearerOnes) {
  std::vector<double> r = VisibleRatios({{0, 0, 10, 10}, {0, 0, 100, 100}}, {50, 5});
  EXPECT_DOUBLE_EQ(r[1], 1.0);
  EXPECT_DOUBLE_EQ(r[0], 0.0);
  r = VisibleRatios({{0, 0, 10, 10}, {0, 0, 10, 10}}, {5, 5});  // equal depth: neither
  EXPECT_DOUBLE_EQ(r[0], 1.0);
  EXPECT_DOUBLE_EQ(r[1], 1.0);
}

}  // namespace
}  // namespace visa::nuscenes

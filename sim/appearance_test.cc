#include "sim/appearance.h"

#include <gtest/gtest.h>

namespace visa::sim {
namespace {

TEST(AppearanceTest, EveryClassHueMapsBackToItsClass) {
  for (int i = 0; i < kNumObjectClasses; ++i) {
    ObjectClass c = ObjectClassAt(i);
    double margin = 0;
    EXPECT_EQ(NearestClassByHue(ClassHue(c), &margin), c);
    EXPECT_GT(margin, 10) << ObjectClassName(c);
  }
}

TEST(AppearanceTest, ConfusableGroupsAreNeighbours) {
  double m = 0;
  // Half-way between bus and truck is ambiguous between exactly those two.
  ObjectClass c = NearestClassByHue(207, &m);
  EXPECT_TRUE(c == ObjectClass::kBus || c == ObjectClass::kTruck);
  EXPECT_LT(m, 1);
  EXPECT_EQ(NearestClassByHue(107), ObjectClass::kBicycle);
  EXPECT_EQ(NearestClassByHue(25), ObjectClass::kTrafficCone);
  EXPECT_EQ(NearestClassByHue(27), ObjectClass::kBarrier);
}

TEST(AppearanceTest, HsvToRgbHitsPrimaries) {
  EXPECT_EQ(HsvToRgb(0, 1, 1), (std::array<uint8_t, 3>{255, 0, 0}));
  EXPECT_EQ(HsvToRgb(120, 1, 1), (std::array<uint8_t, 3>{0, 255, 0}));
  EXPECT_EQ(HsvToRgb(240, 1, 0.5), (std::array<uint8_t, 3>{0, 0, 128}));
  EXPECT_EQ(HsvToRgb(77, 0, 0.2), (std::array<uint8_t, 3>{51, 51, 51}));
}

}  // namespace
}  // namespace visa::sim

#include "core/taxonomy.h"

#include <gtest/gtest.h>

#include <string>
#include <vector>

namespace visa {
namespace {

TEST(TaxonomyTest, ObjectClassesAreInTheFixedOrderWithLabelsOneToTen) {
  const std::vector<std::string> expected = {
      "barrier",    "bicycle",    "bus",          "car",     "construction_vehicle",
      "motorcycle", "pedestrian", "traffic_cone", "trailer", "truck"};
  ASSERT_EQ(expected.size(), static_cast<size_t>(kNumObjectClasses));
  for (int i = 0; i < kNumObjectClasses; ++i) {
    ObjectClass c = ObjectClassAt(i);
    EXPECT_EQ(ObjectClassName(c), expected[i]);
    EXPECT_EQ(OccupancyLabel(c), i + 1);
    EXPECT_EQ(ObjectClassFromName(expected[i]), c);
    EXPECT_EQ(ObjectClassFromOccupancyLabel(i + 1), c);
    EXPECT_EQ(OccupancyClassName(i + 1), expected[i]);
  }
  EXPECT_FALSE(ObjectClassFromOccupancyLabel(0).has_value());
  EXPECT_FALSE(ObjectClassFromOccupancyLabel(11).has_value());
  EXPECT_FALSE(ObjectClassFromName("Bus").has_value());
}

TEST(TaxonomyTest, RareClassesAreThePapersSix) {
  std::vector<std::string> rare;
  for (int i = 0; i < kNumObjectClasses; ++i) {
    if (IsRare(ObjectClassAt(i))) rare.emplace_back(ObjectClassName(ObjectClassAt(i)));
  }
  EXPECT_EQ(rare, (std::vector<std::string>{"bicycle", "bus", "construction_vehicle", "motorcycle",
                                            "traffic_cone", "trailer"}));
}

TEST(TaxonomyTest, OccupancyValuesEndWithStuffAndFree) {
  EXPECT_EQ(OccupancyClassName(0), "others");
  EXPECT_EQ(OccupancyClassName(11), "driveable_surface");
  EXPECT_EQ(OccupancyClassName(16), "vegetation");
  EXPECT_EQ(OccupancyClassName(kOccupancyFree), "free");
}

TEST(TaxonomyTest, AttributeKeysAndPromptNamesAreInOrder) {
  EXPECT_EQ(AttributeKey(Attribute::kVehicleLike), "vehicle_like");
  EXPECT_EQ(AttributePromptName(Attribute::kVehicleLike), "vehicle-like");
  EXPECT_EQ(AttributeKey(Attribute::kThinVerticalObject), "thin_vertical_object");
  EXPECT_EQ(AttributePromptName(Attribute::kTrafficControlObject), "traffic-control object");
  EXPECT_EQ(AttributeFromKey("two_wheeler"), Attribute::kTwoWheeler);
  EXPECT_FALSE(AttributeFromKey("two-wheeler").has_value());
}

TEST(TaxonomyTest, DefaultMatrixMatchesDesign) {
  const AttributeMatrix& m = DefaultAttributeMatrix();
  auto count = [&m](ObjectClass c) {
    int n = 0;
    for (bool b : m.Row(c)) n += b;
    return n;
  };
  EXPECT_EQ(count(ObjectClass::kBarrier), 2);
  EXPECT_EQ(count(ObjectClass::kTrafficCone), 4);
  EXPECT_EQ(count(ObjectClass::kCar), 2);
  EXPECT_TRUE(m.Has(ObjectClass::kBus, Attribute::kLongBody));
  EXPECT_TRUE(m.Has(ObjectClass::kMotorcycle, Attribute::kVehicleLike));
  EXPECT_FALSE(m.Has(ObjectClass::kBicycle, Attribute::kVehicleLike));
  EXPECT_EQ(m.Row(ObjectClass::kTruck), m.Row(ObjectClass::kTrailer));
  EXPECT_NE(m.Row(ObjectClass::kTruck), m.Row(ObjectClass::kConstructionVehicle));
}

TEST(TaxonomyTest, ShortNamesFitTableColumns) {
  for (int l = 0; l < kNumOccupancyValues; ++l) {
    EXPECT_LE(OccupancyShortName(l).size(), 10u) << OccupancyClassName(l);
  }
  EXPECT_EQ(OccupancyShortName(OccupancyLabel(ObjectClass::kConstructionVehicle)), "const.veh");
  EXPECT_EQ(OccupancyShortName(OccupancyLabel(ObjectClass::kBus)), "bus");
}

}  // namespace
}  // namespace visa

#include "core/attribute_matrix_json.h"

#include <gtest/gtest.h>

namespace visa {
namespace {

std::string Error(std::string_view text) {
  StatusOr<AttributeMatrix> m = AttributeMatrixFromJsonText(text);
  return m.ok() ? "OK" : m.status().ToString();
}

// The default matrix as text, with `from` replaced by `to`.
std::string DefaultWith(const std::string& from, const std::string& to) {
  std::string s = AttributeMatrixToJson(DefaultAttributeMatrix()).dump();
  size_t at = s.find(from);
  EXPECT_NE(at, std::string::npos) << from;
  return s.replace(at, from.size(), to);
}

TEST(AttributeMatrixJsonTest, DefaultRoundTrips) {
  const std::string text = AttributeMatrixToJson(DefaultAttributeMatrix()).dump();
  EXPECT_TRUE(text.starts_with(R"({"barrier":["traffic_control_object","static_obstacle"],)"))
      << text;
  StatusOr<AttributeMatrix> m = AttributeMatrixFromJsonText(text);
  ASSERT_TRUE(m.ok()) << m.status().ToString();
  EXPECT_EQ(*m, DefaultAttributeMatrix());
}

TEST(AttributeMatrixJsonTest, OverrideChangesOnlyWhatItSays) {
  StatusOr<AttributeMatrix> m = AttributeMatrixFromJsonText(
      DefaultWith(R"("car":["vehicle_like","box_shaped_object"])", R"("car":["vehicle_like"])"));
  ASSERT_TRUE(m.ok()) << m.status().ToString();
  EXPECT_TRUE(m->Has(ObjectClass::kCar, Attribute::kVehicleLike));
  EXPECT_FALSE(m->Has(ObjectClass::kCar, Attribute::kBoxShapedObject));
  EXPECT_EQ(m->Row(ObjectClass::kTruck), DefaultAttributeMatrix().Row(ObjectClass::kTruck));
}

TEST(AttributeMatrixJsonTest, ErrorsNameWhatIsWrong) {
  EXPECT_EQ(Error("{"), "INVALID_ARGUMENT: attribute matrix: not valid JSON");
  EXPECT_EQ(Error("[]"),
            "INVALID_ARGUMENT: attribute matrix: expected an object of class -> list of attribute "
            "keys");
  EXPECT_EQ(Error(DefaultWith("\"car\":", "\"lorry\":")),
            "INVALID_ARGUMENT: attribute matrix: class 'lorry' is not one of the 10 object "
            "classes (barrier, ..., truck)");
  EXPECT_EQ(Error(DefaultWith("\"car\":[\"vehicle_like\",", "\"car\":[\"vehicle-like\",")),
            "INVALID_ARGUMENT: attribute matrix: car: 'vehicle-like' is not an attribute key "
            "(vehicle_like, large_vehicle, long_body, box_shaped_object, two_wheeler, "
            "vulnerable_road_user, traffic_control_object, construction_like_object, "
            "static_obstacle, thin_vertical_object)");
  EXPECT_EQ(Error(DefaultWith("\"car\":[\"vehicle_like\",",
                              "\"car\":[\"vehicle_like\",\"vehicle_like\",")),
            "INVALID_ARGUMENT: attribute matrix: car: 'vehicle_like' listed twice");
  EXPECT_EQ(Error(DefaultWith("\"car\":[\"vehicle_like\",\"box_shaped_object\"],", "")),
            "INVALID_ARGUMENT: attribute matrix: class 'car' missing (every one of the 10 classes "
            "must be given)");
  EXPECT_EQ(Error(DefaultWith("\"car\":[\"vehicle_like\",\"box_shaped_object\"]", "\"car\":true")),
            "INVALID_ARGUMENT: attribute matrix: car: expected a list of attribute keys");
  EXPECT_EQ(Error(DefaultWith("\"car\":[\"vehicle_like\",\"box_shaped_object\"]", "\"car\":[1]")),
            "INVALID_ARGUMENT: attribute matrix: car: expected attribute keys (strings)");
  EXPECT_EQ(Error(DefaultWith("\"car\":", "\"bus\":[],\"car\":")),
            "INVALID_ARGUMENT: attribute matrix: class 'bus' given twice");
}

}  // namespace
}  // namespace visa

#include "core/taxonomy.h"

#include <cassert>

namespace visa {
namespace {

constexpr std::array<std::string_view, kNumObjectClasses> kClassNames = {
    "barrier",    "bicycle",    "bus",          "car",     "construction_vehicle",
    "motorcycle", "pedestrian", "traffic_cone", "trailer", "truck"};

constexpr std::array<std::string_view, kNumAttributes> kAttributeKeys = {"vehicle_like",
                                                                         "large_vehicle",
                                                                         "long_body",
                                                                         "box_shaped_object",
                                                                         "two_wheeler",
                                                                         "vulnerable_road_user",
                                                                         "traffic_control_object",
                                                                         "construction_like_object",
                                                                         "static_obstacle",
                                                                         "thin_vertical_object"};

constexpr std::array<std::string_view, kNumAttributes> kAttributePromptNames = {
    "vehicle-like",
    "large vehicle",
    "long body",
    "box-shaped object",
    "two-wheeler",
    "vulnerable road user",
    "traffic-control object",
    "construction-like object",
    "static obstacle",
    "thin vertical object"};

constexpr std::array<std::string_view, kNumOccupancyValues> kOccupancyNames = {
    "others",     "barrier",    "bicycle",      "bus",     "car",        "construction_vehicle",
    "motorcycle", "pedestrian", "traffic_cone", "trailer", "truck",      "driveable_surface",
    "other_flat", "sidewalk",   "terrain",      "manmade", "vegetation", "free"};

constexpr std::array<std::string_view, 3> kVisibilityNames = {"clear", "partial", "poor"};

AttributeMatrix BuildDefault() {
  using A = Attribute;
  using C = ObjectClass;
  AttributeMatrix m;
  auto set = [&m](C c, std::initializer_list<A> attrs) {
    for (A a : attrs) m.Set(c, a, true);
  };
  set(C::kBarrier, {A::kTrafficControlObject, A::kStaticObstacle});
  set(C::kBicycle, {A::kTwoWheeler, A::kVulnerableRoadUser, A::kThinVerticalObject});
  set(C::kBus, {A::kVehicleLike, A::kLargeVehicle, A::kLongBody, A::kBoxShapedObject});
  set(C::kCar, {A::kVehicleLike, A::kBoxShapedObject});
  set(C::kConstructionVehicle, {A::kVehicleLike, A::kLargeVehicle, A::kConstructionLikeObject});
  set(C::kMotorcycle, {A::kVehicleLike, A::kTwoWheeler, A::kVulnerableRoadUser});
  set(C::kPedestrian, {A::kVulnerableRoadUser, A::kThinVerticalObject});
  set(C::kTrafficCone, {A::kTrafficControlObject, A::kConstructionLikeObject, A::kStaticObstacle,
                        A::kThinVerticalObject});
  set(C::kTrailer, {A::kVehicleLike, A::kLargeVehicle, A::kLongBody, A::kBoxShapedObject});
  set(C::kTruck, {A::kVehicleLike, A::kLargeVehicle, A::kLongBody, A::kBoxShapedObject});
  return m;
}

}  // namespace

ObjectClass ObjectClassAt(int index) {
  assert(index >= 0 && index < kNumObjectClasses);
  return static_cast<ObjectClass>(index);
}

Attribute AttributeAt(int index) {
  assert(index >= 0 && index < kNumAttributes);
  return static_cast<Attribute>(index);
}

std::string_view ObjectClassName(ObjectClass c) { return kClassNames[Index(c)]; }

std::optional<ObjectClass> ObjectClassFromName(std::string_view name) {
  for (int i = 0; i < kNumObjectClasses; ++i) {
    if (kClassNames[i] == name) return ObjectClassAt(i);
  }
  return std::nullopt;
}

std::optional<ObjectClass> ObjectClassFromOccupancyLabel(int label) {
  if (label < 1 || label > kNumObjectClasses) return std::nullopt;
  return ObjectClassAt(label - 1);
}

bool IsRare(ObjectClass c) {
  switch (c) {
    case ObjectClass::kBicycle:
    case ObjectClass::kBus:
    case ObjectClass::kConstructionVehicle:
    case ObjectClass::kMotorcycle:
    case ObjectClass::kTrafficCone:
    case ObjectClass::kTrailer:
      return true;
    default:
      return false;
  }
}

std::string_view AttributeKey(Attribute a) { return kAttributeKeys[Index(a)]; }
std::string_view AttributePromptName(Attribute a) { return kAttributePromptNames[Index(a)]; }

std::optional<Attribute> AttributeFromKey(std::string_view key) {
  for (int i = 0; i < kNumAttributes; ++i) {
    if (kAttributeKeys[i] == key) return AttributeAt(i);
  }
  return std::nullopt;
}

std::string_view OccupancyClassName(int label) {
  assert(label >= 0 && label < kNumOccupancyValues);
  return kOccupancyNames[label];
}

std::string_view OccupancyShortName(int label) {
  static constexpr std::string_view kShortNames[kNumOccupancyValues] = {
      "others",     "barrier",  "bicycle", "bus",     "car",        "const.veh",
      "motorcycle", "pedestr.", "tr.cone", "trailer", "truck",      "drive.suf",
      "other.flat", "sidewalk", "terrain", "manmade", "vegetation", "free"};
  assert(label >= 0 && label < kNumOccupancyValues);
  return kShortNames[label];
}

std::string_view VisibilityName(Visibility v) { return kVisibilityNames[static_cast<int>(v)]; }

std::optional<Visibility> VisibilityFromName(std::string_view name) {
  for (int i = 0; i < 3; ++i) {
    if (kVisibilityNames[i] == name) return static_cast<Visibility>(i);
  }
  return std::nullopt;
}

const AttributeMatrix& DefaultAttributeMatrix() {
  static const AttributeMatrix kDefault = BuildDefault();
  return kDefault;
}

}  // namespace visa

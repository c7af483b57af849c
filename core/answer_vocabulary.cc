#include "core/answer_vocabulary.h"

#include <unordered_map>

namespace visa {
namespace {

using C = ObjectClass;
using A = Attribute;
using V = Visibility;
using F = AnswerField;

// Synonyms follow nuScenes' category definitions (the nuScenes annotator instructions and the
// devkit's category descriptions): vans, SUVs and jeeps are cars; pick-ups and lorries are
// trucks; trucks hauling building material are trucks, not construction vehicles; scooters and
// vespas are motorcycles; construction workers and police officers are pedestrians. The nuScenes
// category names themselves ("vehicle.bus.rigid") are accepted too.
constexpr ClassSynonym kClassSynonyms[] = {
    // barrier
    {"barrier", C::kBarrier},
    {"barricade", C::kBarrier},
    {"road_barrier", C::kBarrier},
    {"traffic_barrier", C::kBarrier},
    {"concrete_barrier", C::kBarrier},
    {"jersey_barrier", C::kBarrier},
    {"crash_barrier", C::kBarrier},
    {"water_barrier", C::kBarrier},
    {"construction_barrier", C::kBarrier},
    {"movable_object.barrier", C::kBarrier},
    // bicycle
    {"bicycle", C::kBicycle},
    {"bike", C::kBicycle},
    {"pushbike", C::kBicycle},
    {"push_bike", C::kBicycle},
    {"pedal_bike", C::kBicycle},
    {"cycle", C::kBicycle},
    {"e_bike", C::kBicycle},
    {"ebike", C::kBicycle},
    {"electric_bicycle", C::kBicycle},
    {"vehicle.bicycle", C::kBicycle},
    // bus
    {"bus", C::kBus},
    {"coach", C::kBus},
    {"city_bus", C::kBus},
    {"school_bus", C::kBus},
    {"shuttle_bus", C::kBus},
    {"transit_bus", C::kBus},
    {"minibus", C::kBus},
    {"double_decker", C::kBus},
    {"double_decker_bus", C::kBus},
    {"articulated_bus", C::kBus},
    {"bendy_bus", C::kBus},
    {"rigid_bus", C::kBus},
    {"vehicle.bus", C::kBus},
    {"vehicle.bus.bendy", C::kBus},
    {"vehicle.bus.rigid", C::kBus},
    // car
    {"car", C::kCar},
    {"automobile", C::kCar},
    {"passenger_car", C::kCar},
    {"sedan", C::kCar},
    {"saloon", C::kCar},
    {"hatchback", C::kCar},
    {"coupe", C::kCar},
    {"sports_car", C::kCar},
    {"wagon", C::kCar},
    {"station_wagon", C::kCar},
    {"estate_car", C::kCar},
    {"van", C::kCar},
    {"minivan", C::kCar},
    {"suv", C::kCar},
    {"jeep", C::kCar},
    {"taxi", C::kCar},
    {"cab", C::kCar},
    {"vehicle.car", C::kCar},
    // construction_vehicle
    {"construction_vehicle", C::kConstructionVehicle},
    {"construction_machine", C::kConstructionVehicle},
    {"construction_equipment", C::kConstructionVehicle},
    {"excavator", C::kConstructionVehicle},
    {"digger", C::kConstructionVehicle},
    {"bulldozer", C::kConstructionVehicle},
    {"backhoe", C::kConstructionVehicle},
    {"backhoe_loader", C::kConstructionVehicle},
    {"loader", C::kConstructionVehicle},
    {"wheel_loader", C::kConstructionVehicle},
    {"front_loader", C::kConstructionVehicle},
    {"skid_steer", C::kConstructionVehicle},
    {"crane", C::kConstructionVehicle},
    {"mobile_crane", C::kConstructionVehicle},
    {"road_roller", C::kConstructionVehicle},
    {"steamroller", C::kConstructionVehicle},
    {"compactor", C::kConstructionVehicle},
    {"grader", C::kConstructionVehicle},
    {"paver", C::kConstructionVehicle},
    {"forklift", C::kConstructionVehicle},
    {"vehicle.construction", C::kConstructionVehicle},
    // motorcycle
    {"motorcycle", C::kMotorcycle},
    {"motorbike", C::kMotorcycle},
    {"motor_bike", C::kMotorcycle},
    {"motor_cycle", C::kMotorcycle},
    {"scooter", C::kMotorcycle},
    {"motor_scooter", C::kMotorcycle},
    {"moped", C::kMotorcycle},
    {"vespa", C::kMotorcycle},
    {"dirt_bike", C::kMotorcycle},
    {"vehicle.motorcycle", C::kMotorcycle},
    // pedestrian
    {"pedestrian", C::kPedestrian},
    {"person", C::kPedestrian},
    {"people", C::kPedestrian},
    {"human", C::kPedestrian},
    {"adult", C::kPedestrian},
    {"child", C::kPedestrian},
    {"children", C::kPedestrian},
    {"kid", C::kPedestrian},
    {"man", C::kPedestrian},
    {"men", C::kPedestrian},
    {"woman", C::kPedestrian},
    {"women", C::kPedestrian},
    {"boy", C::kPedestrian},
    {"girl", C::kPedestrian},
    {"walker", C::kPedestrian},
    {"jogger", C::kPedestrian},
    {"worker", C::kPedestrian},
    {"construction_worker", C::kPedestrian},
    {"police_officer", C::kPedestrian},
    {"policeman", C::kPedestrian},
    {"human.pedestrian", C::kPedestrian},
    {"human.pedestrian.adult", C::kPedestrian},
    {"human.pedestrian.child", C::kPedestrian},
    {"human.pedestrian.construction_worker", C::kPedestrian},
    {"human.pedestrian.police_officer", C::kPedestrian},
    // traffic_cone
    {"traffic_cone", C::kTrafficCone},
    {"trafficcone", C::kTrafficCone},
    {"cone", C::kTrafficCone},
    {"safety_cone", C::kTrafficCone},
    {"road_cone", C::kTrafficCone},
    {"pylon", C::kTrafficCone},
    {"traffic_pylon", C::kTrafficCone},
    {"movable_object.trafficcone", C::kTrafficCone},
    // trailer
    {"trailer", C::kTrailer},
    {"semi_trailer", C::kTrailer},
    {"semitrailer", C::kTrailer},
    {"truck_trailer", C::kTrailer},
    {"cargo_trailer", C::kTrailer},
    {"utility_trailer", C::kTrailer},
    {"boat_trailer", C::kTrailer},
    {"car_trailer", C::kTrailer},
    {"caravan", C::kTrailer},
    {"camper_trailer", C::kTrailer},
    {"travel_trailer", C::kTrailer},
    {"vehicle.trailer", C::kTrailer},
    // truck
    {"truck", C::kTruck},
    {"lorry", C::kTruck},
    {"pickup", C::kTruck},
    {"pickup_truck", C::kTruck},
    {"pick_up", C::kTruck},
    {"pick_up_truck", C::kTruck},
    {"semi", C::kTruck},
    {"semi_truck", C::kTruck},
    {"semi_tractor", C::kTruck},
    {"tractor_unit", C::kTruck},
    {"box_truck", C::kTruck},
    {"delivery_truck", C::kTruck},
    {"cargo_truck", C::kTruck},
    {"dump_truck", C::kTruck},
    {"tipper_truck", C::kTruck},
    {"garbage_truck", C::kTruck},
    {"refuse_truck", C::kTruck},
    {"tow_truck", C::kTruck},
    {"tanker", C::kTruck},
    {"tanker_truck", C::kTruck},
    {"cement_mixer", C::kTruck},
    {"cement_truck", C::kTruck},
    {"concrete_mixer", C::kTruck},
    {"mixer_truck", C::kTruck},
    {"flatbed", C::kTruck},
    {"flatbed_truck", C::kTruck},
    {"vehicle.truck", C::kTruck},
};

// Every spelling of the prompt names and canonical keys normalizes to the canonical key; these
// are the extra words accepted.
constexpr AttributeSpelling kAttributeSpellings[] = {
    {"vehicle_like", A::kVehicleLike},
    {"vehiclelike", A::kVehicleLike},
    {"large_vehicle", A::kLargeVehicle},
    {"long_body", A::kLongBody},
    {"box_shaped_object", A::kBoxShapedObject},
    {"box_shaped", A::kBoxShapedObject},
    {"two_wheeler", A::kTwoWheeler},
    {"two_wheeled", A::kTwoWheeler},
    {"twowheeler", A::kTwoWheeler},
    {"vulnerable_road_user", A::kVulnerableRoadUser},
    {"vru", A::kVulnerableRoadUser},
    {"traffic_control_object", A::kTrafficControlObject},
    {"traffic_control", A::kTrafficControlObject},
    {"construction_like_object", A::kConstructionLikeObject},
    {"construction_like", A::kConstructionLikeObject},
    {"static_obstacle", A::kStaticObstacle},
    {"thin_vertical_object", A::kThinVerticalObject},
    {"thin_vertical", A::kThinVerticalObject},
};

// Following the prompt's definitions: clear = identifiable; partial = truncated, occluded, tiny
// or blurred but with class evidence; poor = too ambiguous to identify.
constexpr VisibilitySynonym kVisibilitySynonyms[] = {
    {"clear", V::kClear},
    {"good", V::kClear},
    {"high", V::kClear},
    {"full", V::kClear},
    {"visible", V::kClear},
    {"fully_visible", V::kClear},
    {"clearly_visible", V::kClear},
    {"unoccluded", V::kClear},
    {"not_occluded", V::kClear},
    {"excellent", V::kClear},
    {"partial", V::kPartial},
    {"partially", V::kPartial},
    {"partly", V::kPartial},
    {"partially_visible", V::kPartial},
    {"partly_visible", V::kPartial},
    {"partially_occluded", V::kPartial},
    {"occluded", V::kPartial},
    {"truncated", V::kPartial},
    {"medium", V::kPartial},
    {"moderate", V::kPartial},
    {"fair", V::kPartial},
    {"limited", V::kPartial},
    {"blurred", V::kPartial},
    {"blurry", V::kPartial},
    {"tiny", V::kPartial},
    {"poor", V::kPoor},
    {"bad", V::kPoor},
    {"low", V::kPoor},
    {"very_poor", V::kPoor},
    {"very_low", V::kPoor},
    {"not_visible", V::kPoor},
    {"invisible", V::kPoor},
    {"barely_visible", V::kPoor},
    {"ambiguous", V::kPoor},
    {"unclear", V::kPoor},
    {"unidentifiable", V::kPoor},
    {"none", V::kPoor},
};

constexpr FieldAlias kFieldAliases[] = {
    {"nuscenes_class", F::kClass},
    {"class", F::kClass},
    {"object_class", F::kClass},
    {"predicted_class", F::kClass},
    {"class_name", F::kClass},
    {"nuscenes_category", F::kClass},
    {"category", F::kClass},
    {"label", F::kClass},
    {"class_confidence", F::kClassConfidence},
    {"confidence", F::kClassConfidence},
    {"class_conf", F::kClassConfidence},
    {"class_score", F::kClassConfidence},
    {"score", F::kClassConfidence},
    {"possible_confusions", F::kConfusions},
    {"possible_confusion", F::kConfusions},
    {"confusions", F::kConfusions},
    {"confusion_classes", F::kConfusions},
    {"confusable_classes", F::kConfusions},
    {"alternatives", F::kConfusions},
    {"alternative_classes", F::kConfusions},
    {"subtype", F::kSubtype},
    {"sub_type", F::kSubtype},
    {"visual_subtype", F::kSubtype},
    {"attributes", F::kAttributes},
    {"attribute", F::kAttributes},
    {"visual_attributes", F::kAttributes},
    {"binary_attributes", F::kAttributes},
    {"motion_likelihood", F::kMotionLikelihood},
    {"motion", F::kMotionLikelihood},
    {"motion_probability", F::kMotionLikelihood},
    {"moving_likelihood", F::kMotionLikelihood},
    {"motion_score", F::kMotionLikelihood},
    {"visibility", F::kVisibility},
    {"visibility_level", F::kVisibility},
    {"visual_reliability", F::kReliability},
    {"reliability", F::kReliability},
    {"visual_reliability_score", F::kReliability},
    {"reason", F::kReason},
    {"visual_reason", F::kReason},
    {"reasoning", F::kReason},
    {"rationale", F::kReason},
    {"explanation", F::kReason},
};

template <typename Entry, typename Value, size_t N>
std::unordered_map<std::string_view, Value> BuildIndex(const Entry (&table)[N],
                                                       Value Entry::*field) {
  std::unordered_map<std::string_view, Value> m;
  m.reserve(N * 2);
  for (const Entry& e : table) m.emplace(e.word, e.*field);
  return m;
}

template <typename Value>
std::optional<Value> Find(const std::unordered_map<std::string_view, Value>& m,
                          std::string_view word) {
  auto it = m.find(word);
  if (it == m.end()) return std::nullopt;
  return it->second;
}

// Lowercased, separator runs folded to '_', trimmed; written into buf, returns its length, or 0
// when the word is longer than kMaxNameBytes.
size_t NormalizeInto(std::string_view raw, char (&buf)[kMaxNameBytes]) {
  size_t n = 0;
  bool pending_sep = false;
  for (char ch : raw) {
    const bool keep = (ch >= 'a' && ch <= 'z') || (ch >= '0' && ch <= '9') ||
                      (ch >= 'A' && ch <= 'Z') || ch == '.' ||
                      static_cast<unsigned char>(ch) >= 0x80;
    if (!keep) {
      pending_sep = n > 0;
      continue;
    }
    if (ch == '.' && n == 0) continue;  // trimmed at the start
    if (pending_sep && ch != '.' && buf[n - 1] != '.') {
      if (n == kMaxNameBytes) return 0;
      buf[n++] = '_';
    }
    pending_sep = false;
    if (n == kMaxNameBytes) return 0;
    buf[n++] = (ch >= 'A' && ch <= 'Z') ? static_cast<char>(ch - 'A' + 'a') : ch;
  }
  while (n > 0 && buf[n - 1] == '.') --n;  // trimmed at the end ("Car.")
  return n;
}

}  // namespace

std::string NormalizeName(std::string_view raw) {
  char buf[kMaxNameBytes];
  return std::string(buf, NormalizeInto(raw, buf));
}

std::optional<ObjectClass> ClassFromAnyName(std::string_view raw) {
  static const auto kIndex = BuildIndex(kClassSynonyms, &ClassSynonym::cls);
  char buf[kMaxNameBytes];
  const std::string_view w(buf, NormalizeInto(raw, buf));
  if (w.empty()) return std::nullopt;
  if (auto c = Find(kIndex, w)) return c;
  // English plurals: lorries -> lorry, buses -> bus, cars -> car.
  if (w.size() > 3 && w.ends_with("ies")) {
    std::string singular(w.substr(0, w.size() - 3));
    singular += 'y';
    if (auto c = Find(kIndex, std::string_view(singular))) return c;
  }
  if (w.size() > 2 && w.ends_with("es")) {
    if (auto c = Find(kIndex, w.substr(0, w.size() - 2))) return c;
  }
  if (w.size() > 1 && w.ends_with("s")) {
    if (auto c = Find(kIndex, w.substr(0, w.size() - 1))) return c;
  }
  return std::nullopt;
}

std::optional<Attribute> AttributeFromAnyName(std::string_view raw) {
  static const auto kIndex = BuildIndex(kAttributeSpellings, &AttributeSpelling::attribute);
  char buf[kMaxNameBytes];
  return Find(kIndex, std::string_view(buf, NormalizeInto(raw, buf)));
}

std::optional<Visibility> VisibilityFromAnyName(std::string_view raw) {
  static const auto kIndex = BuildIndex(kVisibilitySynonyms, &VisibilitySynonym::visibility);
  char buf[kMaxNameBytes];
  return Find(kIndex, std::string_view(buf, NormalizeInto(raw, buf)));
}

std::optional<AnswerField> AnswerFieldFromAnyName(std::string_view raw) {
  static const auto kIndex = BuildIndex(kFieldAliases, &FieldAlias::field);
  char buf[kMaxNameBytes];
  return Find(kIndex, std::string_view(buf, NormalizeInto(raw, buf)));
}

std::span<const ClassSynonym> ClassSynonyms() { return kClassSynonyms; }
std::span<const AttributeSpelling> AttributeSpellings() { return kAttributeSpellings; }
std::span<const VisibilitySynonym> VisibilitySynonyms() { return kVisibilitySynonyms; }
std::span<const FieldAlias> FieldAliases() { return kFieldAliases; }

}  // namespace visa

#include "core/attribute_matrix_json.h"

#include <array>

namespace visa {
namespace {

Status Bad(const std::string& why) { return Status::InvalidArgument("attribute matrix: " + why); }

}  // namespace

StatusOr<AttributeMatrix> AttributeMatrixFromJson(const nlohmann::json& j) {
  if (!j.is_object()) return Bad("expected an object of class -> list of attribute keys");
  AttributeMatrix m;
  std::array<bool, kNumObjectClasses> seen{};
  for (auto it = j.begin(); it != j.end(); ++it) {
    std::optional<ObjectClass> c = ObjectClassFromName(it.key());
    if (!c) {
      return Bad("class '" + it.key() + "' is not one of the 10 object classes (barrier, ..., " +
                 "truck)");
    }
    seen[Index(*c)] = true;
    const nlohmann::json& row = it.value();
    if (!row.is_array()) return Bad(it.key() + ": expected a list of attribute keys");
    for (const nlohmann::json& e : row) {
      if (!e.is_string()) return Bad(it.key() + ": expected attribute keys (strings)");
      const std::string& key = e.get_ref<const std::string&>();
      std::optional<Attribute> a = AttributeFromKey(key);
      if (!a) {
        return Bad(it.key() + ": '" + key +
                   "' is not an attribute key (vehicle_like, large_vehicle, long_body, "
                   "box_shaped_object, two_wheeler, vulnerable_road_user, "
                   "traffic_control_object, construction_like_object, static_obstacle, "
                   "thin_vertical_object)");
      }
      if (m.Has(*c, *a)) return Bad(it.key() + ": '" + key + "' listed twice");
      m.Set(*c, *a, true);
    }
  }
  for (int i = 0; i < kNumObjectClasses; ++i) {
    if (!seen[i]) {
      return Bad("class '" + std::string(ObjectClassName(ObjectClassAt(i))) +
                 "' missing (every one of the 10 classes must be given)");
    }
  }
  return m;
}

StatusOr<AttributeMatrix> AttributeMatrixFromJsonText(std::string_view text) {
  // Duplicate keys are an error, so parse through a callback that sees every key.
  std::string duplicate;
  std::array<bool, kNumObjectClasses> seen{};
  auto cb = [&](int depth, nlohmann::json::parse_event_t event, nlohmann::json& parsed) {
    if (event == nlohmann::json::parse_event_t::key && depth == 1 && parsed.is_string()) {
      if (auto c = ObjectClassFromName(parsed.get_ref<const std::string&>())) {
        if (seen[Index(*c)] && duplicate.empty()) duplicate = parsed.get<std::string>();
        seen[Index(*c)] = true;
      }
    }
    return true;
  };
  nlohmann::json j =
      nlohmann::json::parse(text.begin(), text.end(), cb, /*allow_exceptions=*/false);
  if (j.is_discarded()) return Bad("not valid JSON");
  if (!duplicate.empty()) return Bad("class '" + duplicate + "' given twice");
  return AttributeMatrixFromJson(j);
}

// The class names sort alphabetically in their fixed order, so nlohmann::json's sorted keys keep
// it.
nlohmann::json AttributeMatrixToJson(const AttributeMatrix& m) {
  nlohmann::json out = nlohmann::json::object();
  for (int i = 0; i < kNumObjectClasses; ++i) {
    const ObjectClass c = ObjectClassAt(i);
    nlohmann::json row = nlohmann::json::array();
    for (int k = 0; k < kNumAttributes; ++k) {
      if (m.Has(c, AttributeAt(k))) row.push_back(AttributeKey(AttributeAt(k)));
    }
    out[std::string(ObjectClassName(c))] = row;
  }
  return out;
}

}  // namespace visa

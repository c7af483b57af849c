// The fixed VISA taxonomy: object classes, occupancy values, attribute keys and the default
// class->attribute matrix M (docs/audit_model.md). This is the one definition in the project.
//
//   ObjectClass c = ObjectClass::kBus;
//   ObjectClassName(c)        -> "bus"
//   OccupancyLabel(c)         -> 3
//   IsRare(c)                 -> true
//   DefaultAttributeMatrix().Has(c, Attribute::kLongBody) -> true
//
// Thread safety: everything here is immutable after static initialization.
#ifndef VISA_CORE_TAXONOMY_H_
#define VISA_CORE_TAXONOMY_H_

#include <array>
#include <cstdint>
#include <optional>
#include <string_view>

namespace visa {

inline constexpr int kNumObjectClasses = 10;
inline constexpr int kNumAttributes = 10;
// Occupancy values 0..17: 0 others/noise, 1..10 object classes, 11..16 stuff, 17 free/empty.
inline constexpr int kNumOccupancyValues = 18;
inline constexpr int kOccupancyFree = 17;

// In the fixed order barrier .. truck (docs/audit_model.md); the value is the index (occupancy
// label minus one).
enum class ObjectClass : uint8_t {
  kBarrier = 0,
  kBicycle,
  kBus,
  kCar,
  kConstructionVehicle,
  kMotorcycle,
  kPedestrian,
  kTrafficCone,
  kTrailer,
  kTruck,
};

// In the fixed order vehicle_like .. thin_vertical_object (docs/audit_model.md).
enum class Attribute : uint8_t {
  kVehicleLike = 0,
  kLargeVehicle,
  kLongBody,
  kBoxShapedObject,
  kTwoWheeler,
  kVulnerableRoadUser,
  kTrafficControlObject,
  kConstructionLikeObject,
  kStaticObstacle,
  kThinVerticalObject,
};

enum class Visibility : uint8_t { kClear = 0, kPartial, kPoor };

inline constexpr int Index(ObjectClass c) { return static_cast<int>(c); }
inline constexpr int Index(Attribute a) { return static_cast<int>(a); }
ObjectClass ObjectClassAt(int index);  // index in [0, 10)
Attribute AttributeAt(int index);      // index in [0, 10)

// "barrier", ..., "truck".
std::string_view ObjectClassName(ObjectClass c);
// Exact canonical name only ("traffic_cone"); synonyms are core/canonicalize's business.
std::optional<ObjectClass> ObjectClassFromName(std::string_view name);
// The occupancy label of an object class: 1..10.
inline constexpr int OccupancyLabel(ObjectClass c) { return Index(c) + 1; }
// The object class of an occupancy label, or nullopt for 0 and 11..17.
std::optional<ObjectClass> ObjectClassFromOccupancyLabel(int label);
// Rare classes of the paper: bicycle, bus, construction_vehicle, motorcycle, traffic_cone, trailer.
bool IsRare(ObjectClass c);

// The canonical key ("vehicle_like") and the prompt's spelling ("vehicle-like").
std::string_view AttributeKey(Attribute a);
std::string_view AttributePromptName(Attribute a);
// Exact canonical key only.
std::optional<Attribute> AttributeFromKey(std::string_view key);

// "others", "barrier", ..., "truck", "driveable_surface", "other_flat", "sidewalk", "terrain",
// "manmade", "vegetation", "free". Label must be in [0, 18).
std::string_view OccupancyClassName(int label);
// At most 10 characters, for table columns and captions: "const.veh", "pedestr.", "tr.cone",
// "drive.suf", "other.flat"; the other names as they are. Label must be in [0, 18).
std::string_view OccupancyShortName(int label);

std::string_view VisibilityName(Visibility v);                        // "clear", "partial", "poor"
std::optional<Visibility> VisibilityFromName(std::string_view name);  // exact only

// The class->attribute matrix M in {0,1}^{10x10}.
class AttributeMatrix {
 public:
  AttributeMatrix() = default;  // all zero
  bool Has(ObjectClass c, Attribute a) const { return rows_[Index(c)][Index(a)]; }
  void Set(ObjectClass c, Attribute a, bool v) { rows_[Index(c)][Index(a)] = v; }
  const std::array<bool, kNumAttributes>& Row(ObjectClass c) const { return rows_[Index(c)]; }
  friend bool operator==(const AttributeMatrix&, const AttributeMatrix&) = default;

 private:
  std::array<std::array<bool, kNumAttributes>, kNumObjectClasses> rows_{};
};

// The default M (docs/audit_model.md has it as a table).
const AttributeMatrix& DefaultAttributeMatrix();

}  // namespace visa

#endif  // VISA_CORE_TAXONOMY_H_

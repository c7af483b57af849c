#include "nuscenes/dataset.h"

#include <utility>

namespace visa::nuscenes {
namespace {

constexpr std::string_view kChannelNames[] = {
    "CAM_FRONT_LEFT", "CAM_FRONT",      "CAM_FRONT_RIGHT", "CAM_BACK_LEFT",
    "CAM_BACK",       "CAM_BACK_RIGHT", "LIDAR_TOP",
};

int Find(const std::unordered_map<Token, int, TokenHash>& m, const Token& t) {
  if (t.empty()) return -1;
  auto it = m.find(t);
  return it == m.end() ? -1 : it->second;
}

}  // namespace

std::string_view ChannelName(Channel c) { return kChannelNames[static_cast<int>(c)]; }

std::optional<Channel> ChannelFromName(std::string_view name) {
  for (int i = 0; i < 7; ++i) {
    if (kChannelNames[i] == name) return static_cast<Channel>(i);
  }
  return std::nullopt;
}

std::optional<ObjectClass> ClassOfCategory(std::string_view n) {
  static const std::pair<std::string_view, ObjectClass> kMap[] = {
      {"movable_object.barrier", ObjectClass::kBarrier},
      {"vehicle.bicycle", ObjectClass::kBicycle},
      {"vehicle.bus.bendy", ObjectClass::kBus},
      {"vehicle.bus.rigid", ObjectClass::kBus},
      {"vehicle.car", ObjectClass::kCar},
      {"vehicle.construction", ObjectClass::kConstructionVehicle},
      {"vehicle.motorcycle", ObjectClass::kMotorcycle},
      {"human.pedestrian.adult", ObjectClass::kPedestrian},
      {"human.pedestrian.child", ObjectClass::kPedestrian},
      {"human.pedestrian.construction_worker", ObjectClass::kPedestrian},
      {"human.pedestrian.police_officer", ObjectClass::kPedestrian},
      {"movable_object.trafficcone", ObjectClass::kTrafficCone},
      {"vehicle.trailer", ObjectClass::kTrailer},
      {"vehicle.truck", ObjectClass::kTruck},
  };
  for (const auto& [name, cls] : kMap) {
    if (name == n) return cls;
  }
  return std::nullopt;
}

int Dataset::FindScene(const Token& t) const { return Find(scene_index_, t); }
int Dataset::FindSample(const Token& t) const { return Find(sample_index_, t); }
int Dataset::FindAnnotation(const Token& t) const { return Find(annotation_index_, t); }
int Dataset::FindInstance(const Token& t) const { return Find(instance_index_, t); }

int Dataset::FindSceneByName(std::string_view name) const {
  for (size_t i = 0; i < scenes_.size(); ++i) {
    if (scenes_[i].name == name) return static_cast<int>(i);
  }
  return -1;
}

const Category& Dataset::CategoryOf(int annotation) const {
  static const Category kNone;
  const Annotation& a = annotations_[annotation];
  if (a.instance < 0) return kNone;
  return categories_[instances_[a.instance].category];
}

Box3D Dataset::AnnotationBox(int annotation) const {
  const Annotation& a = annotations_[annotation];
  return Box3D{a.translation, a.size, a.rotation};
}

const Pose& Dataset::EgoPoseOf(int sample_data) const {
  return ego_poses_[sample_data_[sample_data].ego_pose].ego_to_global;
}

const CalibratedSensor& Dataset::CalibrationOf(int sample_data) const {
  return calibrated_[sample_data_[sample_data].calibrated_sensor];
}

Box3D Dataset::BoxInEgo(int annotation, int sample_data) const {
  return ToFrame(AnnotationBox(annotation), EgoPoseOf(sample_data));
}

Box3D Dataset::GlobalToSensor(const Box3D& global, int sample_data) const {
  return ToFrame(ToFrame(global, EgoPoseOf(sample_data)), CalibrationOf(sample_data).sensor_to_ego);
}

Box3D Dataset::BoxInSensor(int annotation, int sample_data) const {
  return GlobalToSensor(AnnotationBox(annotation), sample_data);
}

}  // namespace visa::nuscenes

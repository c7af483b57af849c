#include "nuscenes/dataset.h"

#include <algorithm>
#include <cassert>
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

std::string Dataset::InstanceKey(int instance) const {
  const Instance& i = instances_[instance];
  return i.key.empty() ? i.token.Hex() : i.key;
}

std::unique_ptr<Dataset> Dataset::WithBoxes(std::vector<Category> categories,
                                            std::vector<Instance> instances,
                                            std::vector<Annotation> annotations) const {
  auto d = std::make_unique<Dataset>();
  d->dataroot_ = dataroot_;
  d->version_ = version_;
  d->scenes_ = scenes_;
  d->samples_ = samples_;
  d->sample_data_ = sample_data_;
  d->calibrated_ = calibrated_;
  d->sensors_ = sensors_;
  d->ego_poses_ = ego_poses_;
  d->scene_index_ = scene_index_;
  d->sample_index_ = sample_index_;
  d->categories_ = std::move(categories);
  d->instances_ = std::move(instances);
  d->annotations_ = std::move(annotations);
  for (Sample& s : d->samples_) s.annotations.clear();
  for (Instance& i : d->instances_) {
    assert(i.category >= 0 && i.category < static_cast<int>(d->categories_.size()));
    i.annotations.clear();
  }
  for (size_t a = 0; a < d->annotations_.size(); ++a) {
    Annotation& ann = d->annotations_[a];
    assert(ann.sample >= 0 && ann.sample < static_cast<int>(d->samples_.size()));
    std::vector<int>& in_sample = d->samples_[ann.sample].annotations;
    ann.box_index = static_cast<int>(in_sample.size());
    in_sample.push_back(static_cast<int>(a));
    if (ann.instance >= 0) d->instances_[ann.instance].annotations.push_back(static_cast<int>(a));
    if (!ann.token.empty()) d->annotation_index_[ann.token] = static_cast<int>(a);
  }
  for (size_t i = 0; i < d->instances_.size(); ++i) {
    Instance& inst = d->instances_[i];
    std::stable_sort(inst.annotations.begin(), inst.annotations.end(), [&](int x, int y) {
      return d->samples_[d->annotations_[x].sample].timestamp <
             d->samples_[d->annotations_[y].sample].timestamp;
    });
    inst.nbr_annotations = static_cast<int>(inst.annotations.size());
    for (size_t k = 0; k < inst.annotations.size(); ++k) {
      Annotation& ann = d->annotations_[inst.annotations[k]];
      ann.prev = k > 0 ? inst.annotations[k - 1] : -1;
      ann.next = k + 1 < inst.annotations.size() ? inst.annotations[k + 1] : -1;
    }
    if (!inst.token.empty()) d->instance_index_[inst.token] = static_cast<int>(i);
  }
  return d;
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

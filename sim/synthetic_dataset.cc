#include "sim/synthetic_dataset.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <filesystem>
#include <optional>
#include <random>
#include <string_view>
#include <thread>

#include "nuscenes/dataset.h"
#include "nuscenes/splits.h"
#include "sim/nuscenes_tables.h"
#include "sim/synthetic_labels.h"
#include "sim/synthetic_paint.h"
#include "sim/synthetic_world.h"

namespace visa::sim {
namespace {

using nuscenes::Box3D;
using nuscenes::Pose;

enum class Place { kLane, kParked, kSidewalk, kRoadEdge, kOffRoad };

struct Kind {
  const char* category;
  Eigen::Vector3d size;  // mean w, l, h (nuScenes-like)
  double speed;          // m/s when moving
  double moving_share;
  Place place;
  double weight;  // relative frequency
};

// Frequencies roughly follow nuScenes (cars and pedestrians dominate; rare classes are rare).
const Kind kKinds[] = {
    {"vehicle.car", {1.95, 4.6, 1.73}, 7, 0.5, Place::kLane, 30},
    {"vehicle.car", {1.95, 4.6, 1.73}, 0, 0, Place::kParked, 14},
    {"human.pedestrian.adult", {0.67, 0.73, 1.77}, 1.3, 0.7, Place::kSidewalk, 18},
    {"human.pedestrian.child", {0.5, 0.5, 1.3}, 1.0, 0.7, Place::kSidewalk, 1.5},
    {"human.pedestrian.construction_worker", {0.7, 0.75, 1.8}, 0.5, 0.3, Place::kRoadEdge, 1.5},
    {"movable_object.barrier", {2.5, 0.5, 0.98}, 0, 0, Place::kRoadEdge, 8},
    {"movable_object.trafficcone", {0.41, 0.41, 1.07}, 0, 0, Place::kRoadEdge, 5},
    {"vehicle.truck", {2.5, 6.9, 2.8}, 6, 0.5, Place::kLane, 5},
    {"vehicle.bus.rigid", {2.9, 11.0, 3.5}, 6, 0.6, Place::kLane, 1.5},
    {"vehicle.bus.bendy", {2.9, 17.0, 3.5}, 6, 0.6, Place::kLane, 0.3},
    {"vehicle.trailer", {2.9, 12.3, 3.9}, 0, 0, Place::kParked, 1.2},
    {"vehicle.construction", {2.8, 6.4, 3.2}, 0.5, 0.2, Place::kOffRoad, 1.2},
    {"vehicle.bicycle", {0.6, 1.7, 1.3}, 4, 0.4, Place::kSidewalk, 1.5},
    {"vehicle.motorcycle", {0.77, 2.1, 1.47}, 8, 0.5, Place::kLane, 1.5},
    {"animal", {0.4, 0.9, 0.6}, 1, 0.5, Place::kSidewalk, 0.3},
    {"movable_object.debris", {0.5, 0.6, 0.3}, 0, 0, Place::kRoadEdge, 0.4},
    {"static_object.bicycle_rack", {1.2, 3.0, 1.1}, 0, 0, Place::kSidewalk, 0.4},
    {"vehicle.emergency.police", {2.0, 5.0, 1.8}, 8, 0.5, Place::kLane, 0.3},
};

struct Object {
  int kind;
  Eigen::Vector3d size;
  double s0, lateral, speed, yaw_offset;  // road coordinates at t = 0
  std::string instance;
};

constexpr double kRange = 50;      // annotated within this distance of the ego
constexpr double kEgoSpeed = 5;    // m/s
constexpr double kSampleDt = 0.5;  // key frames at 2 Hz

Pose EgoAt(double x) {
  Pose p;
  p.translation = {x, RoadCenter(x) - 1.75, 0};
  p.rotation = Eigen::Quaterniond(Eigen::AngleAxisd(RoadHeading(x), Eigen::Vector3d::UnitZ()));
  return p;
}

Box3D ObjectAt(const Object& o, double t) {
  const double s = o.s0 + o.speed * t;
  Box3D b;
  b.size = o.size;
  b.center = {s, RoadCenter(s) + o.lateral, o.size.z() / 2};
  b.orientation = Eigen::Quaterniond(
      Eigen::AngleAxisd(RoadHeading(s) + o.yaw_offset, Eigen::Vector3d::UnitZ()));
  return b;
}

// Half extents of an object's footprint along the road and across it.
Eigen::Vector2d Footprint(const Object& o) {
  const double yaw = std::fmod(std::fabs(o.yaw_offset), M_PI);
  if (yaw < 0.3 || yaw > M_PI - 0.3) return {o.size.y() / 2, o.size.x() / 2};
  if (std::fabs(yaw - M_PI / 2) < 0.3) return {o.size.x() / 2, o.size.y() / 2};
  const double r = o.size.head<2>().norm() / 2;
  return {r, r};
}

// Objects that share a band move at the band's speed, so boxes placed apart stay apart.
std::optional<Object> MakeObject(std::mt19937_64& rng, double x_begin, double x_end,
                                 const std::vector<Object>& others, double lane_speed) {
  std::vector<double> w;
  for (const Kind& k : kKinds) w.push_back(k.weight);
  std::discrete_distribution<int> pick(w.begin(), w.end());
  std::uniform_real_distribution<double> u(0, 1);
  Object o;
  o.kind = pick(rng);
  const Kind& k = kKinds[o.kind];
  o.size = k.size.cwiseProduct(
      Eigen::Vector3d(0.9 + 0.2 * u(rng), 0.9 + 0.2 * u(rng), 0.9 + 0.2 * u(rng)));
  const double side = u(rng) < 0.5 ? 1 : -1;
  o.speed = 0;
  o.yaw_offset = 0;
  switch (k.place) {
    case Place::kLane:  // left lane oncoming
      o.lateral = side * 1.75;
      o.speed = -side * lane_speed;
      o.yaw_offset = side > 0 ? M_PI : 0;
      break;
    case Place::kParked:
      o.lateral = side * (4.9 + 0.2 * u(rng));
      break;
    case Place::kSidewalk:
      if (u(rng) < k.moving_share) {
        o.lateral = side * (7.4 + 1.2 * u(rng));
        o.yaw_offset = u(rng) < 0.5 ? 0 : M_PI;
        o.speed = (o.yaw_offset == 0 ? 1 : -1) * k.speed * (0.7 + 0.6 * u(rng));
      } else {
        o.lateral = side * 9.2;
        o.yaw_offset = u(rng) < 0.5 ? 0 : M_PI;
      }
      break;
    case Place::kRoadEdge:
      o.lateral = side * 6.5;
      o.yaw_offset = std::string_view(k.category) == "movable_object.barrier" ? M_PI / 2 : 0;
      break;
    case Place::kOffRoad:
      o.lateral = side * (13 + 6 * u(rng));
      o.yaw_offset = 2 * M_PI * u(rng);
      break;
  }
  const Eigen::Vector2d f = Footprint(o);
  for (int attempt = 0; attempt < 20; ++attempt) {
    o.s0 = x_begin + (x_end - x_begin) * u(rng);
    bool clash = false;
    for (const Object& p : others) {
      const Eigen::Vector2d g = Footprint(p);
      if (std::fabs(p.s0 - o.s0) < f.x() + g.x() + 0.5 &&
          std::fabs(p.lateral - o.lateral) < f.y() + g.y() + 0.2) {
        clash = true;
        break;
      }
    }
    if (!clash) return o;
  }
  return std::nullopt;
}

std::string VisibilityToken(double distance) {
  if (distance < 15) return "4";
  if (distance < 28) return "3";
  if (distance < 40) return "2";
  return "1";
}

int LidarPoints(const Box3D& b, double distance) {
  const double face = std::max(b.width(), b.length()) * b.height();
  return static_cast<int>(std::min(6000.0, 1500.0 * face / std::max(1.0, distance * distance)));
}

}  // namespace

StatusOr<GeneratedStats> GenerateDataset(const GeneratorOptions& o) {
  if (o.out.empty()) return Status::InvalidArgument("--out: an output directory is required");
  if (o.scenes < 1 || o.samples_per_scene < 1 || o.objects_per_scene < 0 || o.val_scenes < 0 ||
      o.val_scenes > o.scenes) {
    return Status::InvalidArgument("scenes, samples per scene and objects must be positive");
  }
  auto train = nuscenes::SplitScenes("train", "v1.0-trainval");
  auto val = nuscenes::SplitScenes("val", "v1.0-trainval");
  const int n_train = o.scenes - o.val_scenes;
  if (n_train > static_cast<int>(train->size()) || o.val_scenes > static_cast<int>(val->size())) {
    return Status::InvalidArgument("at most 700 train and 150 val scenes");
  }
  TablesBuilder b(o.seed);
  const std::vector<CameraSpec> rig = RealCameraRig();
  b.SetRig(rig, RealLidarPose());
  std::mt19937_64 rng(o.seed);
  GeneratedStats stats;
  std::vector<SampleToRender> frames;
  for (int si = 0; si < o.scenes; ++si) {
    const std::string name = si < n_train ? (*train)[si] : (*val)[si - n_train];
    const std::string scene = b.AddScene(name);
    ++stats.scenes;
    const double x0 = 1000.0 * si;
    const double travel = kEgoSpeed * kSampleDt * (o.samples_per_scene - 1);
    std::vector<Object> objects;
    const double lane_speed = 4 + 6 * std::uniform_real_distribution<double>(0, 1)(rng);
    for (int k = 0; k < o.objects_per_scene; ++k) {
      if (auto obj = MakeObject(rng, x0 - 40, x0 + travel + 50, objects, lane_speed)) {
        objects.push_back(std::move(*obj));
      }
    }
    for (int f = 0; f < o.samples_per_scene; ++f) {
      const double t = f * kSampleDt;
      const Pose ego = EgoAt(x0 + kEgoSpeed * t);
      const int64_t ts = 1531883530000000LL + 20000000LL * si + static_cast<int64_t>(t * 1e6);
      const std::string sample = b.AddSample(scene, ts, ego);
      ++stats.samples;
      SampleToRender frame;
      frame.sample_token = sample;
      frame.scene_name = name;
      frame.ego = ego;
      for (int c = 0; c < 7; ++c) frame.filenames.push_back(b.Filename(sample, c));
      for (size_t oi = 0; oi < objects.size(); ++oi) {
        Object& obj = objects[oi];
        const Box3D box = ObjectAt(obj, t);
        const double dist = (box.center - ego.translation).head<2>().norm();
        if (dist > kRange || dist < 1.0) continue;
        if (obj.instance.empty()) {
          obj.instance = b.AddInstance(kKinds[obj.kind].category);
          ++stats.instances;
        }
        b.AddAnnotation(sample, obj.instance, box, LidarPoints(box, dist), VisibilityToken(dist));
        ++stats.annotations;
        frame.boxes.push_back({box, nuscenes::ClassOfCategory(kKinds[obj.kind].category), obj.kind,
                               static_cast<int>(oi)});
      }
      if (o.images || o.occupancy) frames.push_back(std::move(frame));
    }
  }
  VISA_RETURN_IF_ERROR(b.Write(o.out, o.version));

  // Images and labels, one sample per task.
  std::atomic<size_t> next{0};
  std::atomic<int64_t> images{0}, labels{0};
  std::vector<Status> errors(std::max(1, o.threads));
  auto work = [&](int w) {
    for (size_t i; (i = next++) < frames.size();) {
      const SampleToRender& fr = frames[i];
      if (o.images) {
        for (int c = 0; c < static_cast<int>(rig.size()); ++c) {
          Status s = PaintCamera(fr, rig[c], o.out + "/" + fr.filenames[c], o.jpeg_quality);
          if (!s.ok()) {
            errors[w] = s;
            return;
          }
          ++images;
        }
      }
      if (o.occupancy) {
        Status s = WriteOccupancyLabels(fr, RealLidarPose(), o.out);
        if (!s.ok()) {
          errors[w] = s;
          return;
        }
        ++labels;
      }
    }
  };
  std::vector<std::thread> pool;
  for (int w = 0; w < std::max(1, o.threads); ++w) pool.emplace_back(work, w);
  for (auto& t : pool) t.join();
  for (const Status& s : errors) VISA_RETURN_IF_ERROR(s);
  stats.images = images;
  stats.labels = labels;
  return stats;
}

}  // namespace visa::sim

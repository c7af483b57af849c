#include "sim/noisy_detections.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <string>

#include "core/shard.h"

namespace visa::sim {
namespace {

// splitmix64: a small, platform-independent stream (std::normal_distribution is not).
class Stream {
 public:
  explicit Stream(uint64_t seed) : s_(seed) {}
  uint64_t Next() {
    uint64_t z = (s_ += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
  }
  double Uniform() { return static_cast<double>(Next() >> 11) * 0x1.0p-53; }  // [0, 1)
  double Normal() {                                                           // Box-Muller
    const double u = std::max(Uniform(), 1e-300), v = Uniform();
    return std::sqrt(-2 * std::log(u)) * std::cos(2 * M_PI * v);
  }
  int Poisson(double mean) {  // Knuth; small means only
    const double limit = std::exp(-mean);
    int k = 0;
    for (double p = Uniform(); p > limit && k < 1000; p *= Uniform()) ++k;
    return k;
  }

 private:
  uint64_t s_;
};

ObjectClass Neighbour(ObjectClass c, Stream& r) {
  switch (c) {
    case ObjectClass::kCar:
      return ObjectClass::kTruck;
    case ObjectClass::kTruck:
      return ObjectClass::kCar;
    case ObjectClass::kBus:
    case ObjectClass::kTrailer:
    case ObjectClass::kConstructionVehicle:
      return ObjectClass::kTruck;
    case ObjectClass::kBicycle:
      return ObjectClass::kMotorcycle;
    case ObjectClass::kMotorcycle:
      return r.Uniform() < 0.5 ? ObjectClass::kBicycle : ObjectClass::kPedestrian;
    case ObjectClass::kPedestrian:
      return ObjectClass::kBicycle;
    case ObjectClass::kBarrier:
      return ObjectClass::kTrafficCone;
    case ObjectClass::kTrafficCone:
      return ObjectClass::kBarrier;
  }
  return c;
}

// Typical w, l, h of a class (metres), for false boxes.
Eigen::Vector3d TypicalSize(ObjectClass c) {
  switch (c) {
    case ObjectClass::kBarrier:
      return {2.5, 0.5, 1.0};
    case ObjectClass::kBicycle:
      return {0.6, 1.7, 1.3};
    case ObjectClass::kBus:
      return {2.9, 11.0, 3.5};
    case ObjectClass::kCar:
      return {1.9, 4.6, 1.7};
    case ObjectClass::kConstructionVehicle:
      return {2.8, 6.5, 3.2};
    case ObjectClass::kMotorcycle:
      return {0.8, 2.1, 1.5};
    case ObjectClass::kPedestrian:
      return {0.7, 0.7, 1.8};
    case ObjectClass::kTrafficCone:
      return {0.4, 0.4, 1.0};
    case ObjectClass::kTrailer:
      return {2.9, 12.0, 3.9};
    case ObjectClass::kTruck:
      return {2.5, 7.0, 2.9};
  }
  return {1, 1, 1};
}

double Clip(double s) { return std::clamp(s, 0.01, 1.0); }

}  // namespace

Status CheckNoiseOptions(const NoiseOptions& o) {
  for (auto [name, v] :
       {std::pair{"miss-rate", o.miss_rate}, {"confusion-rate", o.confusion_rate}}) {
    if (!(v >= 0 && v <= 1))
      return Status::InvalidArgument(std::string("--") + name + " must be in [0, 1]");
  }
  for (auto [name, v] : {std::pair{"center-sigma", o.centre_sigma_m},
                         {"size-sigma", o.size_sigma},
                         {"yaw-sigma", o.yaw_sigma_rad},
                         {"velocity-sigma", o.velocity_sigma}}) {
    if (!(v >= 0 && v <= 100))
      return Status::InvalidArgument(std::string("--") + name + " must be in [0, 100]");
  }
  if (!(o.false_positives >= 0 && o.false_positives <= 50)) {
    return Status::InvalidArgument("--false-positives must be in [0, 50] per sample");
  }
  return Status::Ok();
}

tracks::Submission NoisyDetections(const nuscenes::Dataset& ds, const NoiseOptions& o,
                                   NoiseStats* stats) {
  NoiseStats local;
  NoiseStats& st = stats ? *stats : local;
  st = NoiseStats();
  tracks::Submission out;
  out.kind = tracks::SubmissionKind::kDetection;
  out.meta = {{"use_camera", "true"},
              {"use_lidar", "false"},
              {"use_radar", "false"},
              {"use_map", "false"},
              {"use_external", "false"}};
  for (const nuscenes::Scene& scene : ds.scenes()) {
    for (int s : scene.samples) {
      const nuscenes::Sample& sample = ds.sample(s);
      Stream r(o.seed * 0x9E3779B97F4A7C15ull ^ Fnv1a64(sample.token.Hex()));
      tracks::SampleBoxes sb{s, {}};
      for (int a : sample.annotations) {
        const std::optional<ObjectClass> c = ds.CategoryOf(a).object_class;
        if (!c) continue;
        ++st.ground_truth;
        const nuscenes::Annotation& ann = ds.annotation(a);
        // Every draw is made whether or not it is used, so one rate does not shift the others.
        const double miss = r.Uniform(), confuse = r.Uniform();
        const double dx = r.Normal() * o.centre_sigma_m, dy = r.Normal() * o.centre_sigma_m,
                     dz = r.Normal() * o.centre_sigma_m / 2;
        const double dw = r.Normal(), dl = r.Normal(), dh = r.Normal();
        const double dyaw = r.Normal() * o.yaw_sigma_rad;
        const double dvx = r.Normal() * o.velocity_sigma, dvy = r.Normal() * o.velocity_sigma;
        const double score_noise = r.Normal() * 0.05;
        const ObjectClass neighbour = Neighbour(*c, r);
        if (miss < o.miss_rate) {
          ++st.missed;
          continue;
        }
        tracks::SubmissionBox b;
        b.translation = {ann.translation.x() + dx, ann.translation.y() + dy,
                         ann.translation.z() + dz};
        b.size = {std::max(0.05, ann.size.x() * (1 + o.size_sigma * dw)),
                  std::max(0.05, ann.size.y() * (1 + o.size_sigma * dl)),
                  std::max(0.05, ann.size.z() * (1 + o.size_sigma * dh))};
        const Eigen::Quaterniond q =
            (Eigen::AngleAxisd(dyaw, Eigen::Vector3d::UnitZ()) * ann.rotation).normalized();
        b.rotation = {q.w(), q.x(), q.y(), q.z()};
        const int p = ann.prev >= 0 ? ann.prev : a, n = ann.next >= 0 ? ann.next : a;
        const double dt = static_cast<double>(ds.sample(ds.annotation(n).sample).timestamp -
                                              ds.sample(ds.annotation(p).sample).timestamp) *
                          1e-6;
        Eigen::Vector3d v = Eigen::Vector3d::Zero();
        if (dt > 0) v = (ds.annotation(n).translation - ds.annotation(p).translation) / dt;
        b.velocity = {v.x() + dvx, v.y() + dvy};
        b.object_class = *c;
        if (confuse < o.confusion_rate) {
          b.object_class = neighbour;
          ++st.confused;
        }
        b.score = Clip(0.95 - 0.3 * std::hypot(dx, dy) / 2 + score_noise);
        sb.boxes.push_back(b);
      }
      const int fps = sample.lidar >= 0 ? r.Poisson(o.false_positives) : 0;
      const Eigen::Vector3d ego = ds.EgoPoseOf(sample.lidar).translation;
      for (int k = 0; k < fps; ++k) {
        const ObjectClass c = ObjectClassAt(static_cast<int>(r.Next() % kNumObjectClasses));
        const double radius = 40 * std::sqrt(r.Uniform()), angle = 2 * M_PI * r.Uniform();
        const double yaw = 2 * M_PI * r.Uniform();
        const Eigen::Vector3d size = TypicalSize(c);
        tracks::SubmissionBox b;
        b.translation = {ego.x() + radius * std::cos(angle), ego.y() + radius * std::sin(angle),
                         ego.z() + size.z() / 2};
        b.size = {size.x(), size.y(), size.z()};
        b.rotation = {std::cos(yaw / 2), 0, 0, std::sin(yaw / 2)};
        b.velocity = {0, 0};
        b.object_class = c;
        b.score = Clip(0.05 + 0.45 * r.Uniform());
        sb.boxes.push_back(b);
        ++st.false_positives;
      }
      // The devkit's limit; the highest scores stay.
      if (static_cast<int>(sb.boxes.size()) > tracks::kMaxBoxesPerSample) {
        std::stable_sort(sb.boxes.begin(), sb.boxes.end(),
                         [](const auto& x, const auto& y) { return x.score > y.score; });
        sb.boxes.resize(tracks::kMaxBoxesPerSample);
      }
      st.detections += static_cast<int64_t>(sb.boxes.size());
      out.samples.push_back(std::move(sb));
    }
  }
  return out;
}

}  // namespace visa::sim

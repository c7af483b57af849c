#include "tracks/tracker.h"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <string>
#include <unordered_map>
#include <vector>

namespace visa::tracks {
namespace {

struct LiveTrack {
  int32_t id = -1;  // index into the output's track_ids
  ObjectClass object_class = ObjectClass::kCar;
  double x = 0, y = 0;    // last centre (or its prediction), ground plane
  double vx = 0, vy = 0;  // the last matched detection's velocity
  int age = 1;            // frames since the last match, plus one
};

Status CheckOptions(const TrackerOptions& o) {
  for (int c = 0; c < kNumObjectClasses; ++c) {
    if (!(o.gate_m[c] > 0 && o.gate_m[c] < 1000)) {
      return Status::InvalidArgument("the gate of " +
                                     std::string(ObjectClassName(ObjectClassAt(c))) +
                                     " must be in (0, 1000) metres");
    }
  }
  if (!(o.min_score >= 0 && o.min_score <= 1)) {
    return Status::InvalidArgument("min_score must be in [0, 1]");
  }
  if (o.max_age < 1 || o.max_age > 1000) {
    return Status::InvalidArgument("max_age must be in 1..1000 frames");
  }
  return Status::Ok();
}

}  // namespace

std::array<double, kNumObjectClasses> DefaultGates() {
  std::array<double, kNumObjectClasses> g{};
  g[Index(ObjectClass::kCar)] = 4;
  g[Index(ObjectClass::kTruck)] = 4;
  g[Index(ObjectClass::kBus)] = 5.5;
  g[Index(ObjectClass::kTrailer)] = 3;
  g[Index(ObjectClass::kPedestrian)] = 1;
  g[Index(ObjectClass::kMotorcycle)] = 13;
  g[Index(ObjectClass::kBicycle)] = 3;
  g[Index(ObjectClass::kConstructionVehicle)] = 4;
  g[Index(ObjectClass::kBarrier)] = 1;
  g[Index(ObjectClass::kTrafficCone)] = 1;
  return g;
}

StatusOr<Submission> TrackDetections(const Submission& detections, const nuscenes::Dataset& ds,
                                     const TrackerOptions& options, JobControl* job,
                                     TrackStats* stats) {
  if (Status s = CheckOptions(options); !s.ok()) return s;
  if (detections.kind != SubmissionKind::kDetection) {
    return Status::InvalidArgument("the tracker reads a detection submission, not a tracking one");
  }
  TrackStats local;
  TrackStats& st = stats ? *stats : local;
  st = TrackStats();

  std::unordered_map<int, const SampleBoxes*> boxes_of;  // dataset sample -> its detections
  std::vector<char> scene_tracked(ds.scenes().size(), 0);
  for (const SampleBoxes& sb : detections.samples) {
    boxes_of[sb.sample] = &sb;
    scene_tracked[ds.sample(sb.sample).scene] = 1;
    st.detections += static_cast<int64_t>(sb.boxes.size());
  }
  int64_t total = 0;
  for (size_t i = 0; i < ds.scenes().size(); ++i) {
    if (scene_tracked[i]) total += static_cast<int64_t>(ds.scene(i).samples.size());
  }
  if (total == 0) {
    return Status::InvalidArgument(
        "the detections file has no sample of the loaded scenes; nothing to track");
  }
  if (job) job->SetTotal(total);

  Submission out;
  out.kind = SubmissionKind::kTracking;
  out.meta = detections.meta;
  std::vector<LiveTrack> live, next;
  std::vector<int> order;
  std::vector<char> taken;
  for (size_t scene = 0; scene < ds.scenes().size(); ++scene) {
    if (!scene_tracked[scene]) continue;
    ++st.scenes;
    live.clear();
    int64_t last_us = 0;
    bool first = true;
    for (int sample : ds.scene(scene).samples) {
      const int64_t now_us = ds.sample(sample).timestamp;
      const double dt = first ? 0.0 : static_cast<double>(now_us - last_us) * 1e-6;
      first = false;
      last_us = now_us;
      SampleBoxes written{sample, {}};
      auto found = boxes_of.find(sample);
      static const std::vector<SubmissionBox> kNone;
      const std::vector<SubmissionBox>& dets =
          found == boxes_of.end() ? kNone : found->second->boxes;
      if (found == boxes_of.end()) ++st.missing_samples;

      order.resize(dets.size());
      std::iota(order.begin(), order.end(), 0);
      std::stable_sort(order.begin(), order.end(),
                       [&](int a, int b) { return dets[a].score > dets[b].score; });
      taken.assign(live.size(), 0);
      next.clear();
      for (int i : order) {
        const SubmissionBox& d = dets[i];
        // The detection moved back to the previous frame with its own velocity.
        const double px = d.translation[0] - d.velocity[0] * dt;
        const double py = d.translation[1] - d.velocity[1] * dt;
        const double gate = options.gate_m[Index(d.object_class)];
        int best = -1;
        double best_dist = 0;
        for (size_t j = 0; j < live.size(); ++j) {
          if (taken[j] || live[j].object_class != d.object_class) continue;
          const double dist = std::hypot(live[j].x - px, live[j].y - py);
          if (dist <= gate && (best < 0 || dist < best_dist)) {
            best = static_cast<int>(j);
            best_dist = dist;
          }
        }
        int32_t id;
        if (best >= 0) {
          taken[best] = 1;
          id = live[best].id;
        } else if (d.score >= options.min_score) {
          id = static_cast<int32_t>(out.track_ids.size());
          out.track_ids.push_back(std::to_string(out.track_ids.size() + 1));
        } else {
          ++st.unborn;
          continue;
        }
        next.push_back({id, d.object_class, d.translation[0], d.translation[1], d.velocity[0],
                        d.velocity[1], 1});
        SubmissionBox b = d;
        b.attribute = -1;
        b.track = id;
        written.boxes.push_back(b);
      }
      for (size_t j = 0; j < live.size(); ++j) {
        if (taken[j] || live[j].age >= options.max_age) continue;
        LiveTrack t = live[j];
        ++t.age;
        t.x += t.vx * dt;  // moved on: where it should be now
        t.y += t.vy * dt;
        next.push_back(t);
      }
      live.swap(next);
      st.tracked_boxes += static_cast<int64_t>(written.boxes.size());
      out.samples.push_back(std::move(written));
      ++st.samples;
      if (job) job->Add(1);
    }
  }
  st.tracks = static_cast<int64_t>(out.track_ids.size());
  return out;
}

}  // namespace visa::tracks

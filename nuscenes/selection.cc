#include "nuscenes/selection.h"

#include <algorithm>
#include <cmath>
#include <unordered_map>

#include "core/shard.h"
#include "nuscenes/occlusion.h"

namespace visa::nuscenes {
namespace {

double VisibleArea(const BoxView& v) {
  return v.tight.width() * v.tight.height() * v.visibility_ratio;
}

uint64_t Mix(uint64_t x) {  // splitmix64 finalizer
  x += 0x9e3779b97f4a7c15ULL;
  x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ULL;
  x = (x ^ (x >> 27)) * 0x94d049bb133111ebULL;
  return x ^ (x >> 31);
}

struct Choice {
  BoxView view;
  uint64_t draw = 0;  // random mode: the smallest draw wins
  bool set = false;
};

}  // namespace

std::string_view SelectModeName(SelectMode m) {
  switch (m) {
    case SelectMode::kBest:
      return "best";
    case SelectMode::kRandom:
      return "random";
    case SelectMode::kLargest:
      return "largest";
  }
  return "best";
}

StatusOr<SelectMode> SelectModeFromName(std::string_view name) {
  for (SelectMode m : {SelectMode::kBest, SelectMode::kRandom, SelectMode::kLargest}) {
    if (SelectModeName(m) == name) return m;
  }
  return Status::InvalidArgument("unknown selection mode '" + std::string(name) +
                                 "' (best, random, largest)");
}

std::vector<BoxView> SampleViews(const Dataset& ds, int sample, const ViewOptions& o) {
  const Sample& s = ds.sample(sample);
  std::vector<BoxView> out;
  std::vector<Box2D> boxes;
  std::vector<double> depths;
  for (int cam = 0; cam < kNumCameras; ++cam) {
    const int sd = s.cameras[cam];
    if (sd < 0) continue;
    const SampleData& data = ds.data(sd);
    const Eigen::Matrix3d& k = ds.CalibrationOf(sd).intrinsic;
    const size_t first = out.size();
    for (int a : s.annotations) {
      CameraView cv = ProjectBox(ds.BoxInSensor(a, sd), k, data.width, data.height);
      if (!cv.tight) continue;
      BoxView v;
      v.annotation = a;
      v.camera = cam;
      v.sample_data = sd;
      v.tight = *cv.tight;
      v.visible_corners = cv.visible_corners;
      v.depth = cv.depth;
      out.push_back(v);
    }
    boxes.clear();
    depths.clear();
    for (size_t i = first; i < out.size(); ++i) {
      boxes.push_back(out[i].tight);
      depths.push_back(out[i].depth);
    }
    std::vector<double> r = VisibleRatios(boxes, depths);
    for (size_t i = first; i < out.size(); ++i) {
      out[i].visibility_ratio = r[i - first];
      out[i].occluded = IsOccluded(out[i].visibility_ratio, o);
    }
  }
  return out;
}

bool IsCandidate(const Dataset& ds, const BoxView& v, const ViewOptions& o) {
  return ds.CategoryOf(v.annotation).object_class.has_value() &&
         v.visible_corners >= o.min_visible_corners && v.tight.width() >= o.min_box_side &&
         v.tight.height() >= o.min_box_side;
}

bool BetterView(const BoxView& a, const BoxView& b) {
  if (a.occluded != b.occluded) return !a.occluded;
  return VisibleArea(a) > VisibleArea(b);
}

Box2D PaddedBox(const Box2D& t, int width, int height, const ViewOptions& o) {
  const double px = std::max(o.pad_fraction * t.width(), o.min_pad);
  const double py = std::max(o.pad_fraction * t.height(), o.min_pad);
  Box2D p{std::floor(t.x0 - px), std::floor(t.y0 - py), std::ceil(t.x1 + px), std::ceil(t.y1 + py)};
  p.x0 = std::clamp(p.x0, 0.0, static_cast<double>(width));
  p.x1 = std::clamp(p.x1, 0.0, static_cast<double>(width));
  p.y0 = std::clamp(p.y0, 0.0, static_cast<double>(height));
  p.y1 = std::clamp(p.y1, 0.0, static_cast<double>(height));
  return p;
}

std::vector<PlannedCrop> PlanCrops(const Dataset& ds, const SelectOptions& o) {
  // One choice per object: instances by index, instance-less boxes by annotation index.
  std::vector<Choice> by_instance(ds.instances().size());
  std::unordered_map<int, Choice> by_box;
  auto consider = [&](Choice& c, const BoxView& v, const std::string& key) {
    switch (o.mode) {
      case SelectMode::kBest:
        if (!c.set || BetterView(v, c.view)) c = {v, 0, true};
        break;
      case SelectMode::kLargest:
        if (!c.set ||
            v.tight.width() * v.tight.height() > c.view.tight.width() * c.view.tight.height()) {
          c = {v, 0, true};
        }
        break;
      case SelectMode::kRandom: {
        // Order-independent: every candidate gets a draw from (seed, key, frame, camera).
        const Annotation& a = ds.annotation(v.annotation);
        uint64_t d =
            Mix(o.seed ^
                Mix(Fnv1a64(key) ^ Mix(static_cast<uint64_t>(ds.sample(a.sample).frame_index) * 8 +
                                       static_cast<uint64_t>(v.camera))));
        if (!c.set || d < c.draw) c = {v, d, true};
        break;
      }
    }
  };
  for (const Scene& scene : ds.scenes()) {
    for (int s : scene.samples) {
      for (const BoxView& v : SampleViews(ds, s, o.view)) {
        if (!IsCandidate(ds, v, o.view)) continue;
        const Annotation& a = ds.annotation(v.annotation);
        if (a.instance >= 0) {
          consider(by_instance[a.instance], v, ds.instance(a.instance).token.Hex());
        } else {
          const Sample& smp = ds.sample(a.sample);
          consider(by_box[v.annotation], v,
                   FallbackAuditKey(scene.token.Hex(), smp.frame_index, a.box_index));
        }
      }
    }
  }
  std::vector<PlannedCrop> plan;
  auto emit = [&](const BoxView& v) {
    const Annotation& a = ds.annotation(v.annotation);
    const Sample& s = ds.sample(a.sample);
    const Scene& scene = ds.scene(s.scene);
    const SampleData& d = ds.data(v.sample_data);
    const Category& cat = ds.CategoryOf(v.annotation);
    PlannedCrop p;
    p.sample_data = v.sample_data;
    CropRecord& r = p.record;
    r.instance_token = a.instance >= 0 ? ds.instance(a.instance).token.Hex() : "";
    r.annotation_token = a.token.Hex();
    r.scene_token = scene.token.Hex();
    r.scene_name = scene.name;
    r.sample_token = s.token.Hex();
    r.frame_index = s.frame_index;
    r.box_index = a.box_index;
    r.audit_key = !r.instance_token.empty()
                      ? r.instance_token
                      : FallbackAuditKey(r.scene_token, r.frame_index, r.box_index);
    r.camera = std::string(ChannelName(CameraAt(v.camera)));
    r.category_name = cat.name;
    r.annotation_class = cat.object_class;
    r.tight_box = v.tight;
    r.padded_box = PaddedBox(v.tight, d.width, d.height, o.view);
    r.depth = v.depth;
    r.visibility_ratio = v.visibility_ratio;
    r.occluded = v.occluded;
    r.lidar_points = a.num_lidar_pts;
    r.visibility_token =
        a.visibility == 0 ? "" : std::string(1, static_cast<char>('0' + a.visibility));
    r.source_width = d.width;
    r.source_height = d.height;
    r.crop_width = static_cast<int>(r.padded_box.width());
    r.crop_height = static_cast<int>(r.padded_box.height());
    plan.push_back(std::move(p));
  };
  for (const Choice& c : by_instance) {
    if (c.set) emit(c.view);
  }
  for (const auto& [index, c] : by_box) emit(c.view);
  std::sort(plan.begin(), plan.end(), [](const PlannedCrop& a, const PlannedCrop& b) {
    return a.record.audit_key < b.record.audit_key;
  });
  return plan;
}

}  // namespace visa::nuscenes

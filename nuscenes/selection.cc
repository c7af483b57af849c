#include "nuscenes/selection.h"

#include <algorithm>
#include <cmath>
#include <unordered_map>

#include "core/shard.h"
#include "core/view_key.h"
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

double TightArea(const BoxView& v) { return v.tight.width() * v.tight.height(); }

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

std::string_view PriorityRuleName(PriorityRule r) {
  return r == PriorityRule::kRareFirst ? "rare-first" : "none";
}

StatusOr<PriorityRule> PriorityRuleFromName(std::string_view name) {
  for (PriorityRule r : {PriorityRule::kNone, PriorityRule::kRareFirst}) {
    if (PriorityRuleName(r) == name) return r;
  }
  return Status::InvalidArgument("unknown priority rule '" + std::string(name) +
                                 "' (none, rare-first)");
}

int CropPriority(std::optional<ObjectClass> annotation_class, PriorityRule r) {
  return r == PriorityRule::kRareFirst && annotation_class && IsRare(*annotation_class) ? 1 : 0;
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

bool ViewRanking::Before(const Entry& a, const Entry& b) const {
  switch (mode_) {
    case SelectMode::kBest:
      return BetterView(a.view, b.view);
    case SelectMode::kLargest:
      return TightArea(a.view) > TightArea(b.view);
    case SelectMode::kRandom:
      return a.draw < b.draw;
  }
  return false;
}

void ViewRanking::Offer(const BoxView& v, uint64_t draw) {
  const Entry e{v, draw};
  // One view per camera image: a second view of a held image replaces it only when better.
  auto same = std::find_if(held_.begin(), held_.end(),
                           [&](const Entry& h) { return h.view.sample_data == v.sample_data; });
  if (same != held_.end()) {
    if (!Before(e, *same)) return;
    held_.erase(same);
  }
  // After every held view that is not worse (ties: the earlier offer first).
  auto at = std::find_if(held_.begin(), held_.end(), [&](const Entry& h) { return Before(e, h); });
  if (static_cast<size_t>(at - held_.begin()) >= k_) return;
  held_.insert(at, e);
  if (held_.size() > k_) held_.pop_back();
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
  // The views of each object: instances by index, instance-less boxes (one view) by
  // annotation index.
  const int k = std::clamp(o.views, 1, kMaxViews);
  std::vector<ViewRanking> by_instance(ds.instances().size(), ViewRanking(o.mode, k));
  std::unordered_map<int, ViewRanking> by_box;
  auto consider = [&](ViewRanking& c, const BoxView& v, const std::string& key) {
    uint64_t d = 0;
    if (o.mode == SelectMode::kRandom) {
      // Order-independent: every candidate gets a draw from (seed, key, frame, camera).
      const Annotation& a = ds.annotation(v.annotation);
      d = Mix(o.seed ^
              Mix(Fnv1a64(key) ^ Mix(static_cast<uint64_t>(ds.sample(a.sample).frame_index) * 8 +
                                     static_cast<uint64_t>(v.camera))));
    }
    c.Offer(v, d);
  };
  for (const Scene& scene : ds.scenes()) {
    for (int s : scene.samples) {
      for (const BoxView& v : SampleViews(ds, s, o.view)) {
        if (!IsCandidate(ds, v, o.view)) continue;
        const Annotation& a = ds.annotation(v.annotation);
        if (a.instance >= 0) {
          consider(by_instance[a.instance], v, ds.InstanceKey(a.instance));
        } else {
          const Sample& smp = ds.sample(a.sample);
          consider(by_box.try_emplace(v.annotation, o.mode, 1).first->second, v,
                   FallbackAuditKey(scene.token.Hex(), smp.frame_index, a.box_index));
        }
      }
    }
  }
  std::vector<PlannedCrop> plan;
  auto emit = [&](const BoxView& v, int rank) {
    const Annotation& a = ds.annotation(v.annotation);
    const Sample& s = ds.sample(a.sample);
    const Scene& scene = ds.scene(s.scene);
    const SampleData& d = ds.data(v.sample_data);
    const Category& cat = ds.CategoryOf(v.annotation);
    PlannedCrop p;
    p.sample_data = v.sample_data;
    CropRecord& r = p.record;
    r.instance_token = a.instance >= 0 ? ds.InstanceKey(a.instance) : "";
    r.annotation_token = a.token.Hex();
    r.scene_token = scene.token.Hex();
    r.scene_name = scene.name;
    r.sample_token = s.token.Hex();
    r.frame_index = s.frame_index;
    r.box_index = a.box_index;
    const std::string key = !r.instance_token.empty()
                                ? r.instance_token
                                : FallbackAuditKey(r.scene_token, r.frame_index, r.box_index);
    r.audit_key = ViewKey(key, rank);
    r.view_rank = rank;
    if (rank > 0) r.instance_key = key;
    r.priority = CropPriority(cat.object_class, o.priority);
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
  for (const ViewRanking& c : by_instance) {
    for (size_t rank = 0; rank < c.size(); ++rank) emit(c.at(rank), static_cast<int>(rank));
  }
  for (const auto& [index, c] : by_box) {
    if (c.size() > 0) emit(c.at(0), 0);
  }
  std::sort(plan.begin(), plan.end(), [](const PlannedCrop& a, const PlannedCrop& b) {
    return a.record.audit_key < b.record.audit_key;
  });
  return plan;
}

}  // namespace visa::nuscenes

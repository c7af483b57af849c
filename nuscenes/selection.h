// View selection and crop planning (paper, Appendix "Crop extraction and view selection"):
// every box of every sample is projected into the six cameras; a view is a candidate when at
// least two corners are visible and the tight box is at least 24 px on both sides; its visible
// ratio comes from the nearer boxes of the same camera (occlusion.h), and it is occluded below
// 0.3. Each physical object (instance) gets one representative crop over its whole track:
//   best     unoccluded views first, then the larger visible area (tight area x visible
//            ratio); when every view is occluded, the best of those by the same order
//   largest  the largest tight box (ablation)
//   random   a uniformly random candidate view, fixed by the seed (ablation)
// Ties go to the earlier frame, then the camera first in devkit order. A box without an
// instance token is its own object (audit key "<scene_token>/<frame_index>/<box_index>").
// Boxes of categories that are not audited get no crop but still occlude.
//
// Views (SelectOptions::views = K, default 1): an instance gets up to K crops, its K first
// views in the same order, each from a different camera image (sample, camera). View 0 is the
// crop above (audit key = the instance token); view k >= 1 has view_rank k, instance_key = the
// token and audit key ViewKey(token, k) (core/view_key.h). The ranking does not depend on K:
// the views of K are the first K of the views of any larger K. A box without an instance token
// has one view. Priority (SelectOptions::priority): rare-first gives every crop of the paper's
// rare classes (core/taxonomy.h IsRare) priority 1, the others 0 (the queue leases higher
// priority first).
//
//   SelectOptions o;  o.mode = SelectMode::kBest;  o.views = 3;
//   std::vector<PlannedCrop> plan = PlanCrops(*dataset, o);   // sorted by audit key
//
// Thread safety: pure functions over an immutable Dataset; a ViewRanking is a plain value.
#ifndef VISA_NUSCENES_SELECTION_H_
#define VISA_NUSCENES_SELECTION_H_

#include <algorithm>
#include <cstdint>
#include <optional>
#include <string_view>
#include <vector>

#include "core/records.h"
#include "core/status.h"
#include "nuscenes/dataset.h"

namespace visa::nuscenes {

enum class SelectMode { kBest, kRandom, kLargest };
std::string_view SelectModeName(SelectMode m);  // "best", "random", "largest"
StatusOr<SelectMode> SelectModeFromName(std::string_view name);

struct ViewOptions {
  double occlusion_threshold = 0.3;  // occluded when the visible ratio is below this
  int min_visible_corners = 2;
  double min_box_side = 24;  // px, tight box, both sides
  double pad_fraction = 0.10;
  double min_pad = 8;  // px
};

enum class PriorityRule { kNone, kRareFirst };
std::string_view PriorityRuleName(PriorityRule r);  // "none", "rare-first"
StatusOr<PriorityRule> PriorityRuleFromName(std::string_view name);
// The queue priority of a crop of this annotation class: 1 for a rare class under rare-first,
// else 0.
int CropPriority(std::optional<ObjectClass> annotation_class, PriorityRule r);

struct SelectOptions {
  SelectMode mode = SelectMode::kBest;
  uint64_t seed = 0;  // random mode
  ViewOptions view;
  int views = 1;  // views per instance, 1..kMaxViews (core/view_key.h; clamped to it)
  PriorityRule priority = PriorityRule::kNone;
};

// One box seen by one camera of its sample.
struct BoxView {
  int annotation = -1;
  int camera = -1;       // 0..5, Channel order
  int sample_data = -1;  // the camera's key frame
  Box2D tight;
  int visible_corners = 0;
  double depth = 0;
  double visibility_ratio = 1;
  bool occluded = false;
};

// Every view with a tight box, of every box of `sample`, with visible ratios computed among
// all boxes of the sample in that camera (audited or not).
std::vector<BoxView> SampleViews(const Dataset& ds, int sample, const ViewOptions& o);

// Occluded when less than the threshold (0.3) of the tight box is free of nearer boxes; a
// ratio exactly at the threshold is not occluded (the paper: "below").
inline bool IsOccluded(double visible_ratio, const ViewOptions& o) {
  return visible_ratio < o.occlusion_threshold;
}

// Whether a view may be cropped: audited class, enough visible corners (at least 2, inclusive),
// big enough (both sides at least 24 px, inclusive).
bool IsCandidate(const Dataset& ds, const BoxView& v, const ViewOptions& o);

// True when view a is better than view b under the paper's order (unoccluded, then larger
// visible area). Exact ties are false both ways.
bool BetterView(const BoxView& a, const BoxView& b);

// The best views of one object under a selection mode's order, best first: at most `k`, at most
// one per camera image (sample_data; of two views of one image, the better stays). Exact ties
// keep the view offered first (PlanCrops offers frames in order, cameras in devkit order).
// With k = 1 it is the paper's choice of one view.
class ViewRanking {
 public:
  ViewRanking(SelectMode mode, int k) : mode_(mode), k_(static_cast<size_t>(std::max(k, 1))) {}
  // `draw` orders random mode (the smaller first); the other modes ignore it.
  void Offer(const BoxView& v, uint64_t draw = 0);
  size_t size() const { return held_.size(); }
  const BoxView& at(size_t rank) const { return held_[rank].view; }

 private:
  struct Entry {
    BoxView view;
    uint64_t draw = 0;
  };
  bool Before(const Entry& a, const Entry& b) const;  // strictly better

  SelectMode mode_;
  size_t k_;
  std::vector<Entry> held_;
};

// The padded box: 10% of the tight box's width (height) on each side, at least 8 px, rounded
// outwards to whole pixels and clipped to the image.
Box2D PaddedBox(const Box2D& tight, int width, int height, const ViewOptions& o);

struct PlannedCrop {
  CropRecord record;  // everything but image_path, image_hash (set when the JPEG is written)
  int sample_data = -1;
};

// Up to o.views crops per object of the dataset (its loaded scenes), sorted by audit key.
std::vector<PlannedCrop> PlanCrops(const Dataset& ds, const SelectOptions& o);

}  // namespace visa::nuscenes

#endif  // VISA_NUSCENES_SELECTION_H_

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
//   SelectOptions o;  o.mode = SelectMode::kBest;
//   std::vector<PlannedCrop> plan = PlanCrops(*dataset, o);   // sorted by audit key
//
// Thread safety: pure functions over an immutable Dataset.
#ifndef VISA_NUSCENES_SELECTION_H_
#define VISA_NUSCENES_SELECTION_H_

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

struct SelectOptions {
  SelectMode mode = SelectMode::kBest;
  uint64_t seed = 0;  // random mode
  ViewOptions view;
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

// The padded box: 10% of the tight box's width (height) on each side, at least 8 px, rounded
// outwards to whole pixels and clipped to the image.
Box2D PaddedBox(const Box2D& tight, int width, int height, const ViewOptions& o);

struct PlannedCrop {
  CropRecord record;  // everything but image_path, image_hash (set when the JPEG is written)
  int sample_data = -1;
};

// One crop per object of the dataset (its loaded scenes), sorted by audit key.
std::vector<PlannedCrop> PlanCrops(const Dataset& ds, const SelectOptions& o);

}  // namespace visa::nuscenes

#endif  // VISA_NUSCENES_SELECTION_H_

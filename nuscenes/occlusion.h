// Occlusion between projected boxes of one camera, by exact area (no raster): a box's visible
// ratio is the share of its tight box not covered by the union of the tight boxes of nearer
// boxes (smaller center depth).
//
//   double covered = UnionAreaWithin(target, occluders);     // exact, O(n^2 log n)
//   std::vector<double> r = VisibleRatios(boxes, depths);    // one per box
//
// Thread safety: pure functions.
#ifndef VISA_NUSCENES_OCCLUSION_H_
#define VISA_NUSCENES_OCCLUSION_H_

#include <vector>

#include "core/records.h"

namespace visa::nuscenes {

// Area of (union of `rects`) intersected with `clip`.
double UnionAreaWithin(const Box2D& clip, const std::vector<Box2D>& rects);

// For each box i: 1 - area(box_i ∩ union of boxes j with depth_j < depth_i) / area(box_i).
// Equal depths do not occlude each other. A box of zero area has ratio 0.
std::vector<double> VisibleRatios(const std::vector<Box2D>& boxes,
                                  const std::vector<double>& depths);

}  // namespace visa::nuscenes

#endif  // VISA_NUSCENES_OCCLUSION_H_

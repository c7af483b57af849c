// Track-to-voxel grounding (paper, Eq. 2 and Appendix "Voxel grounding and filtering"): the
// matched voxel set of a box is every voxel whose center lies inside the oriented box enlarged
// by box_scale (1.05) and whose dense label equals the box's class; a box needs at least
// min_voxels (4) of them. Only the voxels of the enlarged box's axis-aligned bounding range
// are visited. Sets larger than the caps are sampled without replacement, deterministically
// from the seed and the box key: the first n_inst (<= 4096) voxels serve the instance losses
// and their prefix of n_graph (<= 2048) the graph loss.
//
//   GroundedBox g = GroundBox(Occ3dGrid(), labels, box, ObjectClass::kCar, options, seed);
//   if (g.grounded) { ... g.voxels[0 .. g.n_inst) ... }
//
// Thread safety: pure functions; `labels` is read only.
#ifndef VISA_TRAINER_GROUNDING_H_
#define VISA_TRAINER_GROUNDING_H_

#include <cstdint>
#include <span>
#include <vector>

#include "core/taxonomy.h"
#include "trainer/grid.h"
#include "trainer/oriented_box.h"
#include "trainer/visa_options.h"

namespace visa::trainer {

struct GroundedBox {
  bool grounded = false;      // matched >= min_voxels
  bool outside_grid = false;  // the enlarged box holds no voxel centre of the grid
  int matched = 0;            // voxels passing the box and label tests, before the caps
  int64_t visited = 0;        // voxels whose center was tested (the bounding range)
  // Flat voxel indices: all matched voxels in ascending order when there are at most
  // max_graph_voxels of them, else a seeded sample of n_inst in sampled order.
  std::vector<int64_t> voxels;
  int n_inst = 0;   // voxels[0, n_inst) for L_tax and L_attr
  int n_graph = 0;  // voxels[0, n_graph) for L_graph
};

// `labels` holds grid.VoxelCount() values in [x, y, z] C order. `box` is in the grid's frame
// and is enlarged by options.box_scale here (jitter is applied by the caller, see JitterBox).
GroundedBox GroundBox(const GridSpec& grid, std::span<const uint8_t> labels, const OrientedBox& box,
                      ObjectClass cls, const VisaOptions& options, uint64_t sample_seed);

// Whether the box, enlarged by options.box_scale, holds no voxel centre of the grid (checked on
// its axis-aligned bounds, as GroundBox visits them).
bool OutsideGrid(const GridSpec& grid, const OrientedBox& box, const VisaOptions& options);

// Keeps at most the caps of `voxels` (sampled without replacement from the seed) and sets
// n_inst / n_graph. Shared by the dense path and `visa loss`.
void SampleVoxels(std::vector<int64_t>* voxels, const VisaOptions& options, uint64_t seed,
                  int* n_inst, int* n_graph);
// The same sampling as a permutation of [0, n): used when the voxels are rows of gathered
// logits. Returns the kept row indices in sampled order.
std::vector<int> SampleRows(int n, const VisaOptions& options, uint64_t seed, int* n_inst,
                            int* n_graph);

// The jittered box of the "jittered boxes" ablation: center += N(0, t) per axis, yaw += N(0,
// yaw) about the grid's z axis, each side *= max(0.1, 1 + N(0, scale)).
OrientedBox JitterBox(const OrientedBox& box, const VisaOptions& options, uint64_t seed);

}  // namespace visa::trainer

#endif  // VISA_TRAINER_GROUNDING_H_

// VISA on a frame whose logits live elsewhere (a GPU tensor): the frame is computed in two
// passes of the trainer's dense path (trainer/visa_frame.h), so that only the rows of the
// touched voxels ever cross to the CPU.
//
//   StatusOr<std::vector<int64_t>> v = TouchedVoxels(frame, grid, labels, lookup, options);
//   ... gather logits[v[n], :] into rows (n-th row of num_classes doubles) ...
//   StatusOr<FrameResult> r = FrameFromRows(frame, grid, labels, *v, rows, 18, lookup, options);
//
// Pass 1 runs ComputeVisaFrame over a constant view (stride 0: no dense buffer). Which voxels
// the losses read depends only on the boxes, labels, audits, options and seed, never on the
// logit values, so its gradient's voxel list is exactly the set pass 2 needs. Pass 2 reads the
// rows where they are, through a per-thread map from voxel to row (LogitsView::Rows), and runs
// ComputeVisaFrame again; it fails if the losses read a voxel whose row was not given.
//
// Logits the core can read where they are (a CPU tensor of any strides) need one pass only:
// ComputeVisaFrame on a strided LogitsView gives the same result as these two passes.
//
// Errors: those of ComputeVisaFrame; INVALID_ARGUMENT for a voxel out of the grid, a
// non-finite logit, or a missing row. Thread safety: safe on different threads (the map is
// per thread: grid.VoxelCount() int32s, kept for the thread's life).
#ifndef VISA_PYTHON_GATHERED_FRAME_H_
#define VISA_PYTHON_GATHERED_FRAME_H_

#include <cstdint>
#include <span>
#include <vector>

#include "core/status.h"
#include "trainer/visa_frame.h"

namespace visa::python {

StatusOr<std::vector<int64_t>> TouchedVoxels(const trainer::Frame& frame,
                                             const trainer::GridSpec& grid,
                                             std::span<const uint8_t> labels, int num_classes,
                                             const trainer::AuditLookup& audits,
                                             const trainer::VisaOptions& options,
                                             const trainer::DatasetConfusionPrior* prior = nullptr);

// `rows` holds voxels.size() * num_classes logits, row n for voxels[n].
StatusOr<trainer::FrameResult> FrameFromRows(const trainer::Frame& frame,
                                             const trainer::GridSpec& grid,
                                             std::span<const uint8_t> labels,
                                             std::span<const int64_t> voxels, const double* rows,
                                             int num_classes, const trainer::AuditLookup& audits,
                                             const trainer::VisaOptions& options,
                                             const trainer::DatasetConfusionPrior* prior = nullptr);

}  // namespace visa::python

#endif  // VISA_PYTHON_GATHERED_FRAME_H_

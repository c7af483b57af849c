#include "python/gathered_frame.h"

#include <cmath>
#include <memory>
#include <string>

namespace visa::python {

using trainer::FrameResult;
using trainer::LogitsView;

StatusOr<std::vector<int64_t>> TouchedVoxels(const trainer::Frame& frame,
                                             const trainer::GridSpec& grid,
                                             std::span<const uint8_t> labels, int num_classes,
                                             const trainer::AuditLookup& audits,
                                             const trainer::VisaOptions& options,
                                             const trainer::DatasetConfusionPrior* prior) {
  static const double kZero = 0;
  LogitsView constant(&kZero, grid.VoxelCount(), num_classes, /*voxel_stride=*/0,
                      /*class_stride=*/0);
  StatusOr<FrameResult> r =
      trainer::ComputeVisaFrame(frame, grid, labels, constant, audits, options, prior);
  if (!r.ok()) return r.status();
  return std::move(r->grad.voxels);
}

StatusOr<FrameResult> FrameFromRows(const trainer::Frame& frame, const trainer::GridSpec& grid,
                                    std::span<const uint8_t> labels,
                                    std::span<const int64_t> voxels, const double* rows,
                                    int num_classes, const trainer::AuditLookup& audits,
                                    const trainer::VisaOptions& options,
                                    const trainer::DatasetConfusionPrior* prior) {
  if (num_classes <= 0) return Status::InvalidArgument("num_classes must be positive");
  const int64_t n_vox = grid.VoxelCount();
  const size_t need = static_cast<size_t>(n_vox) * num_classes;
  // The dense buffer and a mark per voxel (given in this call), reused across calls.
  thread_local std::unique_ptr<double[]> dense;
  thread_local size_t dense_size = 0;
  thread_local std::vector<uint8_t> given;
  if (dense_size < need) {
    dense = std::make_unique<double[]>(need);  // zeroed once
    dense_size = need;
  }
  if (static_cast<int64_t>(given.size()) < n_vox) given.assign(n_vox, 0);
  struct Unmark {
    std::span<const int64_t> v;
    int64_t n;
    ~Unmark() {
      for (int64_t x : v)
        if (x >= 0 && x < n) given[x] = 0;
    }
  } unmark{voxels, n_vox};

  for (size_t n = 0; n < voxels.size(); ++n) {
    const int64_t v = voxels[n];
    if (v < 0 || v >= n_vox) {
      return Status::InvalidArgument("voxels[" + std::to_string(n) + "] = " + std::to_string(v) +
                                     ": outside the " + std::string(grid.name) + " grid");
    }
    const double* src = rows + n * num_classes;
    for (int c = 0; c < num_classes; ++c) {
      if (!std::isfinite(src[c])) {
        return Status::InvalidArgument("logit of voxel " + std::to_string(v) + ", class " +
                                       std::to_string(c) + " is not finite");
      }
    }
    std::copy(src, src + num_classes, dense.get() + static_cast<size_t>(v) * num_classes);
    given[v] = 1;
  }
  LogitsView view = LogitsView::ChannelsLast(dense.get(), n_vox, num_classes);
  StatusOr<FrameResult> r =
      trainer::ComputeVisaFrame(frame, grid, labels, view, audits, options, prior);
  if (!r.ok()) return r.status();
  for (int64_t v : r->grad.voxels) {
    if (!given[v]) {
      return Status::InvalidArgument("the losses read voxel " + std::to_string(v) +
                                     ", whose logits were not given (gather the voxels that "
                                     "TouchedVoxels returns for the same frame and options)");
    }
  }
  return r;
}

}  // namespace visa::python

#include "python/gathered_frame.h"

#include <climits>
#include <cmath>
#include <memory>
#include <string>

namespace visa::python {

using trainer::FrameResult;
using trainer::LogitsView;

namespace {

Status NotFinite(int64_t voxel, int cls) {
  return Status::InvalidArgument("logit of voxel " + std::to_string(voxel) + ", class " +
                                 std::to_string(cls) + " is not finite");
}

}  // namespace

StatusOr<std::vector<int64_t>> TouchedVoxels(const trainer::Frame& frame,
                                             const trainer::GridSpec& grid,
                                             std::span<const uint8_t> labels, int num_classes,
                                             const trainer::AuditLookup& audits,
                                             const trainer::VisaOptions& options,
                                             const trainer::DatasetConfusionPrior* prior) {
  static const double kZero = 0;
  LogitsView constant(&kZero, grid.VoxelCount(), num_classes, /*voxel_stride=*/0,
                      /*class_stride=*/0);
  StatusOr<FrameResult> r = trainer::ComputeVisaFrame(frame, grid, labels, constant, audits,
                                                      options, prior, /*gradient_values=*/false);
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
  if (voxels.size() > static_cast<size_t>(INT32_MAX)) {
    return Status::InvalidArgument("more than 2^31 voxels given");
  }
  // The row of each voxel given in this call (-1: none), reused across calls and reset on
  // return: the rows stay where the caller put them (no dense copy of the grid's logits).
  thread_local std::vector<int32_t> row_of;
  if (static_cast<int64_t>(row_of.size()) < n_vox) row_of.assign(n_vox, -1);
  struct Unmark {
    std::span<const int64_t> v;
    int64_t n;
    ~Unmark() {
      for (int64_t x : v)
        if (x >= 0 && x < n) row_of[x] = -1;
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
      if (!std::isfinite(src[c])) return NotFinite(v, c);
    }
    row_of[v] = static_cast<int32_t>(n);  // a voxel listed twice: its last row
  }
  LogitsView view = LogitsView::Rows(rows, row_of.data(), n_vox, num_classes);
  StatusOr<FrameResult> r =
      trainer::ComputeVisaFrame(frame, grid, labels, view, audits, options, prior);
  if (!r.ok()) return r.status();
  for (int64_t v : r->grad.voxels) {
    if (row_of[v] < 0) {
      return Status::InvalidArgument("the losses read voxel " + std::to_string(v) +
                                     ", whose logits were not given (gather the voxels that "
                                     "TouchedVoxels returns for the same frame and options)");
    }
  }
  return r;
}

}  // namespace visa::python

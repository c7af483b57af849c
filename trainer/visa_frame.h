// VISA for one training frame end to end: jitter (if asked), grounding, audit matching (or a
// non-VLM prior), gathering the logits of the sampled voxels, the three losses, and the sparse
// gradient d(total)/d(logit) of every voxel touched, for any training framework to add to its
// own backward pass.
//
//   LogitsView z = LogitsView::ChannelsLast(logits.data(), grid.VoxelCount(), 18);
//   StatusOr<FrameResult> r = ComputeVisaFrame(frame, Occ3dGrid(), labels, z, lookup, options);
//   for (size_t n = 0; n < r->grad.voxels.size(); ++n)
//     add r->grad.Row(n)[0 .. 18) to the gradient of voxel r->grad.voxels[n];
//
// Seeds: the frame seed mixes options.seed with the sample token (else scene/frame index);
// each box's seed mixes the frame seed with its audit key. Change options.seed per step for
// fresh samples; the same seed gives the same samples.
//
// Errors: INVALID_ARGUMENT when labels or logits do not cover the grid, the channel layout
// does not fit, or a logit the losses read is not finite (named by voxel and class: the first
// in gradient-voxel order, then class order). Thread safety: pure function; safe to call
// concurrently on different frames.
#ifndef VISA_TRAINER_VISA_FRAME_H_
#define VISA_TRAINER_VISA_FRAME_H_

#include <algorithm>
#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "core/status.h"
#include "trainer/audit_match.h"
#include "trainer/box_usage.h"
#include "trainer/frame.h"
#include "trainer/grid.h"
#include "trainer/priors.h"
#include "trainer/visa_losses.h"

namespace visa::trainer {

// A read-only strided view of dense logits: logit(v, c) = data[v * voxel_stride + c *
// class_stride], v the flat voxel index of the grid. Does not own the data.
class LogitsView {
 public:
  LogitsView(const float* data, int64_t num_voxels, int num_classes, int64_t voxel_stride,
             int64_t class_stride)
      : f_(data),
        voxels_(num_voxels),
        classes_(num_classes),
        vs_(voxel_stride),
        cs_(class_stride) {}
  LogitsView(const double* data, int64_t num_voxels, int num_classes, int64_t voxel_stride,
             int64_t class_stride)
      : d_(data),
        voxels_(num_voxels),
        classes_(num_classes),
        vs_(voxel_stride),
        cs_(class_stride) {}
  // [voxel][class] (e.g. a PyTorch tensor X x Y x Z x C) and [class][voxel] (C x X x Y x Z).
  template <typename T>
  static LogitsView ChannelsLast(const T* data, int64_t num_voxels, int num_classes) {
    return LogitsView(data, num_voxels, num_classes, num_classes, 1);
  }
  template <typename T>
  static LogitsView ChannelsFirst(const T* data, int64_t num_voxels, int num_classes) {
    return LogitsView(data, num_voxels, num_classes, 1, num_voxels);
  }
  // Logits given for some voxels only, as rows: logit(v, c) = rows[row_of[v] * num_classes + c]
  // when row_of[v] >= 0, else 0 (a voxel without a row reads as zeros; the caller checks that
  // none was needed). row_of has num_voxels entries. Does not own either array.
  static LogitsView Rows(const double* rows, const int32_t* row_of, int64_t num_voxels,
                         int num_classes) {
    LogitsView v(rows, num_voxels, num_classes, num_classes, 1);
    v.row_of_ = row_of;
    return v;
  }

  int64_t num_voxels() const { return voxels_; }
  int num_classes() const { return classes_; }
  double At(int64_t v, int c) const {
    if (row_of_ != nullptr) {
      return row_of_[v] < 0 ? 0.0 : d_[static_cast<int64_t>(row_of_[v]) * classes_ + c];
    }
    int64_t i = v * vs_ + c * cs_;
    return f_ != nullptr ? static_cast<double>(f_[i]) : d_[i];
  }
  // out[n * num_classes + c] = At(voxels[n], c) for n in [0, count).
  void Gather(const int64_t* voxels, int count, double* out) const {
    if (row_of_ != nullptr) {
      for (int n = 0; n < count; ++n, out += classes_) {
        const int32_t r = row_of_[voxels[n]];
        if (r < 0) {
          std::fill(out, out + classes_, 0.0);
        } else {
          std::copy(d_ + static_cast<int64_t>(r) * classes_, d_ + (r + int64_t{1}) * classes_, out);
        }
      }
      return;
    }
    for (int n = 0; n < count; ++n, out += classes_) {
      const int64_t base = voxels[n] * vs_;
      if (f_ != nullptr) {
        for (int c = 0; c < classes_; ++c) out[c] = f_[base + c * cs_];
      } else {
        for (int c = 0; c < classes_; ++c) out[c] = d_[base + c * cs_];
      }
    }
  }

 private:
  const float* f_ = nullptr;
  const double* d_ = nullptr;
  const int32_t* row_of_ = nullptr;  // Rows(): the row of each voxel, -1 for none
  int64_t voxels_;
  int classes_;
  int64_t vs_, cs_;
};

// d(total)/d(logit) for the touched voxels: each voxel once, in the order the boxes first touch
// them; values row-major, num_classes per voxel (the contributions of overlapping boxes
// summed). Every voxel not listed has zero gradient.
struct SparseGradient {
  int num_classes = 0;
  std::vector<int64_t> voxels;
  std::vector<double> values;
  const double* Row(size_t n) const { return values.data() + n * num_classes; }
};

struct FrameBoxReport {
  std::string audit_key;
  bool audited = false;  // a usable audit (or the prior) supplied a target
  int matched = 0;       // matched voxels before the caps
  int64_t visited = 0;   // voxels tested
  int n_inst = 0, n_graph = 0;
  // Per loss (tax, attr, graph): kUsed, or why the loss did not use the box.
  LossReasons why{};
  bool outside_grid = false;  // the enlarged box holds no voxel centre of the grid
  BoxTarget target;
  BoxLossInfo loss;
};

struct FrameResult {
  LossOutput losses;  // per-box gradients moved into `grad`
  SparseGradient grad;
  std::vector<FrameBoxReport> boxes;  // one per frame box, in frame order
  BoxUsage usage;                     // of these boxes (see trainer/box_usage.h for warnings)
};

// `labels`: grid.VoxelCount() occupancy values. `dataset_prior` is used by
// Prior::kDatasetConfusion only. gradient_values = false: grad.voxels only, grad.values stays
// empty (which voxels the losses read, for a caller that gathers their logits first).
StatusOr<FrameResult> ComputeVisaFrame(const Frame& frame, const GridSpec& grid,
                                       std::span<const uint8_t> labels, const LogitsView& logits,
                                       const AuditLookup& audits, const VisaOptions& options,
                                       const DatasetConfusionPrior* dataset_prior = nullptr,
                                       bool gradient_values = true);

// The same into `result`, reusing the capacity of its vectors: a caller that keeps its results
// allocates no gradient memory in steady state (fresh megabytes cost page faults). `result` is
// overwritten; on an error its contents are unspecified.
Status ComputeVisaFrameInto(const Frame& frame, const GridSpec& grid,
                            std::span<const uint8_t> labels, const LogitsView& logits,
                            const AuditLookup& audits, const VisaOptions& options,
                            const DatasetConfusionPrior* dataset_prior, bool gradient_values,
                            FrameResult* result);

// The seeds of ComputeVisaFrame, exposed so that `visa loss` and tests sample identically.
uint64_t FrameSeed(const Frame& frame, const VisaOptions& options);
uint64_t BoxSeed(uint64_t frame_seed, const std::string& audit_key);
// Derived streams of a box seed.
inline constexpr uint64_t kPriorityStream = 1, kVoxelStream = 2, kJitterStream = 3,
                          kPriorStream = 4;

}  // namespace visa::trainer

#endif  // VISA_TRAINER_VISA_FRAME_H_

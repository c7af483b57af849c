#include "trainer/visa_frame.h"

#include <algorithm>
#include <cmath>
#include <memory>

#include "core/audit_ranges.h"
#include "core/shard.h"
#include "trainer/det_random.h"
#include "trainer/grounding.h"

namespace visa::trainer {

namespace {

// Whether all n values are finite: x * 0 is 0 for a finite x and NaN otherwise; four sums keep
// the adds independent (the rows are in cache right after their gather).
bool AllFinite(const double* x, size_t n) {
  double acc[4] = {0, 0, 0, 0};
  size_t i = 0;
  for (; i + 4 <= n; i += 4) {
    for (int k = 0; k < 4; ++k) acc[k] += x[i + k] * 0.0;
  }
  for (; i < n; ++i) acc[0] += x[i] * 0.0;
  return acc[0] + acc[1] + acc[2] + acc[3] == 0.0;
}

}  // namespace

uint64_t FrameSeed(const Frame& frame, const VisaOptions& o) {
  std::string key = !frame.sample_token.empty()
                        ? frame.sample_token
                        : frame.scene_token + "/" + std::to_string(frame.frame_index);
  return MixSeed(o.seed, Fnv1a64(key));
}

uint64_t BoxSeed(uint64_t frame_seed, const std::string& audit_key) {
  return MixSeed(frame_seed, Fnv1a64(audit_key));
}

StatusOr<FrameResult> ComputeVisaFrame(const Frame& frame, const GridSpec& grid,
                                       std::span<const uint8_t> labels, const LogitsView& logits,
                                       const AuditLookup& audits, const VisaOptions& o,
                                       const DatasetConfusionPrior* dataset_prior,
                                       bool gradient_values) {
  FrameResult result;
  VISA_RETURN_IF_ERROR(ComputeVisaFrameInto(frame, grid, labels, logits, audits, o, dataset_prior,
                                            gradient_values, &result));
  return result;
}

Status ComputeVisaFrameInto(const Frame& frame, const GridSpec& grid,
                            std::span<const uint8_t> labels, const LogitsView& logits,
                            const AuditLookup& audits, const VisaOptions& o,
                            const DatasetConfusionPrior* dataset_prior, bool gradient_values,
                            FrameResult* out) {
  if (static_cast<int64_t>(labels.size()) != grid.VoxelCount()) {
    return Status::InvalidArgument("labels: " + std::to_string(labels.size()) +
                                   " values for a grid of " + std::to_string(grid.VoxelCount()));
  }
  if (logits.num_voxels() != grid.VoxelCount()) {
    return Status::InvalidArgument("logits: " + std::to_string(logits.num_voxels()) +
                                   " voxels for a grid of " + std::to_string(grid.VoxelCount()));
  }
  const int nc = logits.num_classes();
  const uint64_t frame_seed = FrameSeed(frame, o);
  FrameResult& result = *out;
  result.losses = LossOutput();
  result.grad.voxels.clear();  // the vectors keep their capacity
  result.grad.values.clear();
  result.boxes.assign(frame.boxes.size(), FrameBoxReport());
  result.usage = BoxUsage();

  std::vector<LossBox> loss_boxes;
  std::vector<int> loss_to_frame;
  std::vector<std::vector<int64_t>> box_voxels;
  std::vector<size_t> offsets;  // of each loss box's rows in `scratch`
  std::vector<bool> finite;     // of each loss box's gathered logits
  // Gathered logits of every loss box, back to back; reused across calls (no page faults and
  // no zero fill on the hot path).
  thread_local std::unique_ptr<double[]> scratch;
  thread_local size_t scratch_capacity = 0;
  size_t scratch_used = 0;
  for (size_t b = 0; b < frame.boxes.size(); ++b) {
    const FrameBox& fb = frame.boxes[b];
    FrameBoxReport& rep = result.boxes[b];
    rep.audit_key = AuditKeyOf(frame, fb);
    const uint64_t box_seed = BoxSeed(frame_seed, rep.audit_key);

    rep.outside_grid = OutsideGrid(grid, fb.box, o);

    std::optional<CanonicalAudit> audit;
    SkipReason match = SkipReason::kNoAudit;
    if (o.prior == Prior::kVlmAudits) {
      if (const AuditRecord* r = MatchAudit(frame, fb, audits, o, &match)) {
        // A number outside its range would scale the loss without bound (a reliability of 50
        // multiplies it 55-fold; 1e308 makes it infinite): refused, naming the audit.
        if (Status v = CheckAuditRanges(r->audit, ""); !v.ok()) {
          return Status::InvalidArgument("audit '" + r->key() + "' (box " + std::to_string(b) +
                                         " of frame " + std::to_string(frame.frame_index) +
                                         "): " + v.message() +
                                         "; the losses take audits in their documented ranges "
                                         "only (fix or drop that record)");
        }
        audit = r->audit;
      }
    } else {
      audit = PriorAudit(o.prior, fb.cls, o, dataset_prior, MixSeed(box_seed, kPriorStream));
    }
    if (!audit) {
      rep.why = ReasonsForAll(match, o);
      continue;
    }
    rep.target = TargetFromAudit(fb.cls, *audit, o);
    rep.audited = true;
    rep.why = rep.target.why;
    if (!rep.target.tax && !rep.target.attr && !rep.target.graph) continue;

    OrientedBox box =
        o.jitter_boxes ? JitterBox(fb.box, o, MixSeed(box_seed, kJitterStream)) : fb.box;
    GroundedBox g = GroundBox(grid, labels, box, fb.cls, o, MixSeed(box_seed, kVoxelStream));
    rep.matched = g.matched;
    rep.visited = g.visited;
    if (!g.grounded) {
      const SkipReason why = g.outside_grid   ? SkipReason::kOutsideGrid
                             : g.matched == 0 ? SkipReason::kNoClassVoxels
                                              : SkipReason::kFewVoxels;
      for (SkipReason& w : rep.why) {
        if (w == SkipReason::kUsed) w = why;
      }
      continue;
    }
    rep.n_inst = g.n_inst;
    rep.n_graph = g.n_graph;

    const size_t need = scratch_used + static_cast<size_t>(g.n_inst) * nc;
    if (need > scratch_capacity) {
      size_t cap = std::max(need, 2 * scratch_capacity);
      auto bigger = std::make_unique_for_overwrite<double[]>(cap);
      std::copy(scratch.get(), scratch.get() + scratch_used, bigger.get());
      scratch = std::move(bigger);
      scratch_capacity = cap;
    }
    offsets.push_back(scratch_used);
    logits.Gather(g.voxels.data(), g.n_inst, scratch.get() + scratch_used);
    finite.push_back(AllFinite(scratch.get() + scratch_used, need - scratch_used));
    scratch_used = need;
    box_voxels.push_back(std::move(g.voxels));
    LossBox lb;
    lb.target = rep.target;
    lb.n_inst = rep.n_inst;
    lb.n_graph = rep.n_graph;
    lb.priority = MixSeed(box_seed, kPriorityStream);
    loss_boxes.push_back(std::move(lb));
    loss_to_frame.push_back(static_cast<int>(b));
  }
  std::vector<double*> buffers(loss_boxes.size());
  for (size_t i = 0; i < loss_boxes.size(); ++i) {
    loss_boxes[i].logits = buffers[i] = scratch.get() + offsets[i];
  }
  // Where a box's first non-finite logit is (row * nc + class), found before the losses
  // overwrite the rows with their gradient; -1 for none.
  std::vector<int64_t> bad_at(loss_boxes.size(), -1);
  for (size_t i = 0; i < loss_boxes.size(); ++i) {
    if (finite[i]) continue;
    const int64_t count = static_cast<int64_t>(loss_boxes[i].n_inst) * nc;
    for (int64_t k = 0; k < count && bad_at[i] < 0; ++k) {
      if (!std::isfinite(buffers[i][k])) bad_at[i] = k;
    }
  }
  VISA_RETURN_IF_ERROR(
      internal::ComputeVisaLossesInPlace(loss_boxes, buffers, nc, o, frame_seed, &result.losses));

  // A non-finite logit fails the frame when a loss reads it, i.e. when its box is in a loss;
  // the first such box holds the first such voxel in gradient order.
  for (size_t i = 0; i < loss_boxes.size(); ++i) {
    const BoxLossInfo& info = result.losses.boxes[i];
    if (bad_at[i] < 0 || !(info.in_tax || info.in_attr || info.in_graph)) continue;
    return Status::InvalidArgument("logit of voxel " +
                                   std::to_string(box_voxels[i][bad_at[i] / nc]) + ", class " +
                                   std::to_string(bad_at[i] % nc) + " is not finite");
  }

  // Scatter: each touched voxel gets one row, in first-touch order; the rows of a voxel that
  // several boxes share are summed. `slot` maps a voxel to its row and is reset afterwards.
  thread_local std::vector<int32_t> slot;
  if (static_cast<int64_t>(slot.size()) < grid.VoxelCount()) slot.assign(grid.VoxelCount(), -1);
  SparseGradient& g = result.grad;
  g.num_classes = nc;
  g.voxels.reserve(scratch_used / std::max(nc, 1));
  if (gradient_values) g.values.reserve(scratch_used);
  for (size_t i = 0; i < loss_boxes.size(); ++i) {
    const BoxLossInfo& info = result.losses.boxes[i];
    FrameBoxReport& rep = result.boxes[loss_to_frame[i]];
    rep.loss = info;
    MarkCapped(info, &rep.why);
    if (!(info.in_tax || info.in_attr || info.in_graph)) continue;
    for (int v = 0; v < loss_boxes[i].n_inst; ++v) {
      const int64_t voxel = box_voxels[i][v];
      int32_t& row = slot[voxel];
      const double* src = buffers[i] + static_cast<size_t>(v) * nc;
      if (row < 0) {
        row = static_cast<int32_t>(g.voxels.size());
        g.voxels.push_back(voxel);
        if (gradient_values) g.values.insert(g.values.end(), src, src + nc);
      } else if (gradient_values) {
        double* dst = g.values.data() + static_cast<size_t>(row) * nc;
        for (int c = 0; c < nc; ++c) dst[c] += src[c];
      }
    }
  }
  for (int64_t v : g.voxels) slot[v] = -1;
  for (const FrameBoxReport& rep : result.boxes) result.usage.AddBox(rep.why, rep.outside_grid);
  for (GraphEdge& e : result.losses.edges) {  // report frame box indices
    e.i = loss_to_frame[e.i];
    e.j = loss_to_frame[e.j];
  }
  return Status::Ok();
}

}  // namespace visa::trainer

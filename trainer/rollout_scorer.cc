#include "trainer/rollout_scorer.h"

#include "trainer/nuscenes_frames.h"
#include "trainer/rollout.h"

namespace visa::trainer {

namespace fs = std::filesystem;

RolloutScorer::RolloutScorer(const nuscenes::Dataset& ds, const std::map<fs::path, int>& sample_of,
                             std::vector<int> horizons, const EvalSpec& spec, const GridSpec& grid,
                             fs::path gt_root)
    : ds_(ds),
      spec_(spec),
      grid_(grid),
      gt_root_(std::move(gt_root)),
      cache_(horizons.empty() ? 1 : static_cast<size_t>(horizons.back()) + 2) {
  for (const auto& [rel, s] : sample_of) gt_of_sample_[s] = rel;
  for (int k : horizons) {
    HorizonMetrics h;
    h.horizon = k;
    horizons_.push_back(h);
    evals_.emplace_back(spec, grid);
  }
}

Status RolloutScorer::Add(int sample, std::span<const uint8_t> pred) {
  for (size_t h = 0; h < horizons_.size(); ++h) {
    const int target = SampleAfter(ds_, sample, horizons_[h].horizon);
    if (target < 0) {
      ++horizons_[h].skipped_end;
      continue;
    }
    auto it = gt_of_sample_.find(target);
    if (it == gt_of_sample_.end()) {
      ++horizons_[h].skipped_no_label;
      continue;
    }
    StatusOr<nuscenes::Pose> from = GridPoseAt(ds_, sample, grid_.frame);
    if (!from.ok()) return from.status();
    StatusOr<nuscenes::Pose> to = GridPoseAt(ds_, target, grid_.frame);
    if (!to.ok()) return to.status();
    StatusOr<const GroundTruth*> future = cache_.Get(gt_root_ / it->second, spec_, grid_);
    if (!future.ok()) return future.status();
    WarpedGrid w = WarpToFrame(pred, grid_, TargetToSource(*to, *from));
    if (Status s = evals_[h].Add((*future)->labels, w.labels, (*future)->mask, w.scored); !s.ok()) {
      return s;
    }
  }
  return Status::Ok();
}

std::vector<HorizonMetrics> RolloutScorer::Result() const {
  std::vector<HorizonMetrics> out = horizons_;
  for (size_t h = 0; h < out.size(); ++h) out[h].metrics = evals_[h].Result();
  return out;
}

}  // namespace visa::trainer

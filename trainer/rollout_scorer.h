// The ego-motion-compensated static-world rollout of `visa eval --rollout`, frame by frame: each
// frame's prediction is warped into the grid frame of the sample k key frames later (WarpToFrame,
// with the ego poses of the nuScenes tables) and scored against that sample's labels, voxels
// without a source left out. Frames whose scene ends before t+k, or whose t+k has no label file,
// are counted per horizon.
//
//   RolloutScorer r(ds, sample_of, {1, 2, 3}, spec, grid, gt_root);
//   for (each frame in time order) r.Add(sample, pred);
//   std::vector<HorizonMetrics> hs = r.Result();   // every horizon, frames 0 included
//
// Errors: the pose lookups' and the label readers' (naming the file). Not thread safe.
#ifndef VISA_TRAINER_ROLLOUT_SCORER_H_
#define VISA_TRAINER_ROLLOUT_SCORER_H_

#include <filesystem>
#include <map>
#include <span>
#include <vector>

#include "core/status.h"
#include "nuscenes/dataset.h"
#include "trainer/eval_inputs.h"
#include "trainer/forecast.h"
#include "trainer/occupancy_metrics.h"

namespace visa::trainer {

class RolloutScorer {
 public:
  // `sample_of`: ground-truth file (relative to `gt_root`) -> sample. `ds` and `grid` must
  // outlive the scorer.
  RolloutScorer(const nuscenes::Dataset& ds, const std::map<std::filesystem::path, int>& sample_of,
                std::vector<int> horizons, const EvalSpec& spec, const GridSpec& grid,
                std::filesystem::path gt_root);

  // The prediction of `sample` (grid.VoxelCount() labels), at every horizon.
  Status Add(int sample, std::span<const uint8_t> pred);
  std::vector<HorizonMetrics> Result() const;

 private:
  const nuscenes::Dataset& ds_;
  std::map<int, std::filesystem::path> gt_of_sample_;
  EvalSpec spec_;
  const GridSpec& grid_;
  std::filesystem::path gt_root_;
  std::vector<HorizonMetrics> horizons_;
  std::vector<OccupancyEvaluator> evals_;
  GroundTruthCache cache_;
};

}  // namespace visa::trainer

#endif  // VISA_TRAINER_ROLLOUT_SCORER_H_

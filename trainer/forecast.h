// OccWorld-style forecasting: a model's own forecast of the occupancy k key frames (k x 0.5 s)
// after a start frame t, scored against the labels of t+k, both in the grid frame of t+k, with
// no warp and every voxel the protocol scores (OccWorld's eval_metric_stp3.py compares
// result_dict['sem_pred'] with target_occs frame by frame). Every horizon is scored on the same
// start frames: a start frame whose window t..t+max(k) runs past the end of its scene, or one
// of whose frames t+k has no label or no prediction, is left out of all horizons and counted.
//
// Layout (OccWorld writes no forecast files; this project's): the forecast made at t for
// horizon k is PRED/<k>/<the path of t+k's ground-truth file under --gt> (the other extension,
// .npz <-> .npy, is accepted too).
//
//   StatusOr<ForecastPlan> plan = PlanForecast(ds, sample_of, {1, 2, 3, 4, 5, 6});
//   FindForecastPredictions(*plan, pred_root, /*allow_missing=*/false);
//   StatusOr<ForecastResult> r = EvaluateForecast(*plan, gt_root, spec, grid, &progress);
//   std::optional<ForecastSummary> s = OccWorldSummary(r->horizons);  // mean of 1, 2 and 3 s
//
// Errors: INVALID_ARGUMENT naming the first missing prediction; the readers' errors. Thread
// safety: pure functions (EvaluateForecast reads files and calls its job on the caller's
// thread).
#ifndef VISA_TRAINER_FORECAST_H_
#define VISA_TRAINER_FORECAST_H_

#include <cstdint>
#include <filesystem>
#include <map>
#include <optional>
#include <vector>

#include "core/job_control.h"
#include "core/status.h"
#include "nuscenes/dataset.h"
#include "trainer/grid.h"
#include "trainer/occupancy_metrics.h"

namespace visa::trainer {

// One horizon's figures and the frames left out of it (a rollout's or a forecast's).
struct HorizonMetrics {
  int horizon = 0;  // key frames; 0.5 s each
  OccupancyMetrics metrics;
  int64_t skipped_end = 0;            // t + k (a forecast: t + the largest k) past the scene
  int64_t skipped_no_label = 0;       // a frame t + k without a ground-truth file
  int64_t skipped_no_prediction = 0;  // a forecast's window with a prediction missing
};

struct ForecastWindow {
  int start = -1;                                // the sample t
  std::vector<std::filesystem::path> targets;    // per horizon: t+k's ground truth, relative
  std::vector<std::filesystem::path> forecasts;  // per horizon: the prediction file
};

struct ForecastPlan {
  std::vector<int> horizons;            // ascending, >= 1
  std::vector<ForecastWindow> windows;  // in time order within each scene
  int64_t candidates = 0;  // ground-truth frames naming a sample: the possible start frames
  int64_t skipped_end = 0, skipped_no_label = 0, skipped_no_prediction = 0;
};

// The windows over every ground-truth file that names a sample (`sample_of`, relative path ->
// sample), for the ascending `horizons`.
ForecastPlan PlanForecast(const nuscenes::Dataset& ds,
                          const std::map<std::filesystem::path, int>& sample_of,
                          std::vector<int> horizons);

// Fills each window's forecasts from PRED/<k>/. A window missing one: INVALID_ARGUMENT naming
// it unless `allow_missing`, which drops the window from every horizon and counts it.
Status FindForecastPredictions(ForecastPlan& plan, const std::filesystem::path& pred_root,
                               bool allow_missing);

struct ForecastResult {
  std::vector<HorizonMetrics> horizons;  // per horizon of the plan, over the windows done
  bool interrupted = false;              // the job asked to stop before the last window
};

// Scores each window's forecasts against the labels of t+k. `job` (core/job_control.h;
// nullptr: none, not owned) is told the windows and gets one unit per window; its stop
// request is polled between windows, and a stop ends the scoring there (`interrupted`).
StatusOr<ForecastResult> EvaluateForecast(const ForecastPlan& plan,
                                          const std::filesystem::path& gt_root,
                                          const EvalSpec& spec, const GridSpec& grid,
                                          JobControl* job);

// OccWorld's summary row (eval_metric_stp3.py: `(val_iou[1] + val_iou[3] + val_iou[5]) / 3`
// over its six 0.5 s steps): the mean over the horizons 2, 4 and 6 (1 s, 2 s, 3 s). nullopt
// unless all three were scored on at least one frame.
struct ForecastSummary {
  double iou = 0, miou = 0, object_miou = 0, rare_miou = 0;
};
std::optional<ForecastSummary> OccWorldSummary(const std::vector<HorizonMetrics>& horizons);

}  // namespace visa::trainer

#endif  // VISA_TRAINER_FORECAST_H_

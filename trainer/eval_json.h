// The JSON form of `visa eval --json`, which `visa report` reads back: one file per run.
//
//   {"method": "OccWorld + VISA", "run": "seed1", "protocol": "occ3d",
//    "spec": {"classes": [0, ...], "mask": "camera", "ignore_gt_noise": false,
//             "ignore_label0": false, "zero_is_empty": false, "geometry": "not_free",
//             "absent": "skip"},
//    "frames": 6019, "all": {METRICS}, "near_20m": {METRICS},
//    "rollout": [HORIZON, ...],                                    (only with --rollout)
//    "forecast": [HORIZON, ...],                                   (only with --forecast)
//    "forecast_summary": {"horizons": [2, 4, 6], "iou", "miou", "object_miou",
//                         "rare_miou"}}       (with --forecast, when 2, 4 and 6 were scored)
//   HORIZON = {"horizon": 1, "seconds": 0.5, "frames": N, "skipped_end_of_scene": N,
//              "skipped_no_label": N, "skipped_no_prediction": N,
//              "all": {METRICS} or null, "near_20m": {METRICS} or null}
//              (every horizon asked for; null metrics when it has 0 frames)
//   METRICS = {"iou", "miou", "object_miou", "rare_miou": percent or null,
//              "class_iou": {"barrier": percent or null, ...} (the spec's classes), "voxels"}
// A forecast run has no per-frame evaluation: its "frames" counts the start frames scored and
// its "all" and "near_20m" are null.
//
// Thread safety: pure functions.
#ifndef VISA_TRAINER_EVAL_JSON_H_
#define VISA_TRAINER_EVAL_JSON_H_

#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "trainer/forecast.h"
#include "trainer/occupancy_metrics.h"

namespace visa::trainer {

nlohmann::json MetricSetToJson(const MetricSet& s, const EvalSpec& spec);
nlohmann::json EvalSpecToJson(const EvalSpec& spec);
// The head of a run's file: method, run, protocol, spec, frames, all, near_20m.
nlohmann::json MetricsToJson(const OccupancyMetrics& m, const std::string& method,
                             const std::string& run);
// One HORIZON entry.
nlohmann::json HorizonToJson(const HorizonMetrics& h);
nlohmann::json ForecastSummaryToJson(const ForecastSummary& s);
// A per-frame run's file: the head, and "rollout" when `with_rollout`.
nlohmann::json FrameEvalToJson(const OccupancyMetrics& m,
                               const std::vector<HorizonMetrics>& rollout, bool with_rollout,
                               const std::string& method, const std::string& run);
// A forecast run's file: the head of the first horizon with "frames" its start frames and null
// "all" and "near_20m", "forecast", and "forecast_summary" when there is one.
nlohmann::json ForecastEvalToJson(const std::vector<HorizonMetrics>& horizons,
                                  const std::optional<ForecastSummary>& summary,
                                  const std::string& method, const std::string& run);

}  // namespace visa::trainer

#endif  // VISA_TRAINER_EVAL_JSON_H_

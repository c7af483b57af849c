// The JSON form of `visa eval --json`, which `visa report` reads back: one file per run.
//
//   {"method": "OccWorld + VISA", "run": "seed1", "protocol": "occ3d",
//    "spec": {"classes": [0, ...], "mask": "camera", "ignore_gt_noise": false, "absent": "skip"},
//    "frames": 6019, "all": {METRICS}, "near_20m": {METRICS},
//    "rollout": [{"horizon": 1, "seconds": 0.5, "frames": N, "skipped": M,
//                 "all": {METRICS}, "near_20m": {METRICS}}, ...]}      (only with --rollout)
//   METRICS = {"iou", "miou", "object_miou", "rare_miou": percent or null,
//              "class_iou": {"barrier": percent or null, ...} (the spec's classes), "voxels"}
//
// Thread safety: pure functions.
#ifndef VISA_TRAINER_EVAL_JSON_H_
#define VISA_TRAINER_EVAL_JSON_H_

#include <nlohmann/json.hpp>

#include "trainer/occupancy_metrics.h"

namespace visa::trainer {

nlohmann::json MetricSetToJson(const MetricSet& s, const EvalSpec& spec);
nlohmann::json EvalSpecToJson(const EvalSpec& spec);
// The head of a run's file: method, run, protocol, spec, frames, all, near_20m.
nlohmann::json MetricsToJson(const OccupancyMetrics& m, const std::string& method,
                             const std::string& run);

}  // namespace visa::trainer

#endif  // VISA_TRAINER_EVAL_JSON_H_

// The driver of `visa eval` beneath its flags: the ground-truth files found under the ground
// truth's root, each paired with its prediction under the predictions' root, matched with its
// nuScenes sample for a rollout (and put in time order), then scored frame by frame; and the
// plan of a forecast over the same files. The command parses flags, calls these and prints.
//
//   StatusOr<std::vector<fs::path>> gts = FindGroundTruth(pred_root, gt_root, spec.protocol);
//   StatusOr<EvalFrames> f = PairWithPredictions(*gts, gt_root, pred_root, allow_missing);
//   StatusOr<FrameEvalResult> r = EvaluateFrames(*f, {gt_root, spec}, {}, &progress);
//
// Errors: INVALID_ARGUMENT or NOT_FOUND whose message names the flag (--pred, --gt,
// --dataroot, --rollout, --forecast), the file and what to do, as `visa eval` prints it after
// "visa eval: "; the readers' errors, naming the file. Thread safety: pure functions over the
// file system; the job (core/job_control.h) is called on the caller's thread.
#ifndef VISA_TRAINER_EVAL_DRIVER_H_
#define VISA_TRAINER_EVAL_DRIVER_H_

#include <filesystem>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "core/job_control.h"
#include "core/status.h"
#include "nuscenes/dataset.h"
#include "trainer/forecast.h"
#include "trainer/occupancy_metrics.h"

namespace visa::trainer {

// One ground-truth frame and its prediction.
struct FramePair {
  std::filesystem::path gt;    // relative to the ground truth's root
  std::filesystem::path pred;  // under the predictions' root
  int sample = -1;             // in the dataset, once matched for a rollout
};

// The frames of a per-frame evaluation.
struct EvalFrames {
  std::vector<std::filesystem::path> gts;      // every ground-truth file, relative, sorted
  std::vector<FramePair> pairs;                // those with a prediction
  std::vector<std::filesystem::path> missing;  // those without (kept only with allow_missing)
};

// Which dataset the poses come from, as the messages name it (--dataroot, --version).
struct EvalDataset {
  std::string dataroot, version;
};

// Every ground-truth file under `gt_root` as `protocol` lays them out, relative and sorted,
// once both roots are directories. Errors name the root that is not a directory, or say that
// no ground truth is there and which layout the protocol reads.
StatusOr<std::vector<std::filesystem::path>> FindGroundTruth(const std::filesystem::path& pred_root,
                                                             const std::filesystem::path& gt_root,
                                                             Protocol protocol);

// Each ground-truth file paired with the prediction at its relative path. Errors: some frames
// without a prediction (unless `allow_missing`, which keeps them in `missing`), or none with one.
StatusOr<EvalFrames> PairWithPredictions(std::vector<std::filesystem::path> gts,
                                         const std::filesystem::path& gt_root,
                                         const std::filesystem::path& pred_root,
                                         bool allow_missing);

// The nuScenes tables of `d`; an error names --dataroot.
StatusOr<std::unique_ptr<nuscenes::Dataset>> LoadEvalDataset(const EvalDataset& d);

// For a rollout: each pair's sample of `ds`, the pairs in time order within each scene (frames
// naming no sample first), and `sample_of` (ground-truth file -> sample). Returns a warning
// ("" when none) when some frames name no sample; an error when none does.
StatusOr<std::string> MatchSamples(const nuscenes::Dataset& ds, const EvalDataset& d,
                                   Protocol protocol, EvalFrames* frames,
                                   std::map<std::filesystem::path, int>* sample_of);

// What EvaluateFrames reads besides the frames.
struct EvalRoots {
  std::filesystem::path gt_root;
  EvalSpec spec;
};

// The rollout's inputs: the dataset (which must outlive the call), the samples of the ground
// truth, the horizons (ascending, >= 1).
struct RolloutInputs {
  const nuscenes::Dataset* dataset = nullptr;  // null: no rollout
  std::map<std::filesystem::path, int> sample_of;
  std::vector<int> horizons;
};

struct FrameEvalResult {
  OccupancyMetrics metrics;             // over the frames done
  std::vector<HorizonMetrics> rollout;  // per horizon, with a rollout
  bool interrupted = false;             // the job asked to stop before the last frame
};

// Scores every pair in order (the rollout's horizons too). `job` (nullptr: none, not owned)
// gets one unit per frame, and its stop request is polled before each frame. Errors: the
// readers', the evaluator's naming the prediction, the rollout's prefixed
// "--rollout: <prediction>: ".
StatusOr<FrameEvalResult> EvaluateFrames(const EvalFrames& frames, const EvalRoots& roots,
                                         const RolloutInputs& rollout, JobControl* job);

// A forecast's plan over the ground truth's samples of `ds`, with the forecasts found under
// `pred_root` (forecast.h). Errors: no ground-truth file names a sample of the dataset; a
// forecast missing (unless `allow_missing`).
StatusOr<ForecastPlan> PlanForecastEval(const nuscenes::Dataset& ds, const EvalDataset& d,
                                        const std::vector<std::filesystem::path>& gts,
                                        Protocol protocol, const std::vector<int>& horizons,
                                        const std::filesystem::path& pred_root, bool allow_missing);
// INVALID_ARGUMENT when a plan has no start frame to score (nothing would be evaluated).
Status CheckForecastWindows(const ForecastPlan& plan);

}  // namespace visa::trainer

#endif  // VISA_TRAINER_EVAL_DRIVER_H_

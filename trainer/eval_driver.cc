#include "trainer/eval_driver.h"

#include <algorithm>
#include <optional>
#include <utility>

#include "nuscenes/reader.h"
#include "trainer/eval_inputs.h"
#include "trainer/rollout_scorer.h"

namespace visa::trainer {

namespace fs = std::filesystem;

StatusOr<std::vector<fs::path>> FindGroundTruth(const fs::path& pred_root, const fs::path& gt_root,
                                                Protocol protocol) {
  for (const auto& [flag, dir] : {std::pair{"--pred", pred_root}, std::pair{"--gt", gt_root}}) {
    if (!fs::is_directory(dir)) {
      return Status::NotFound(std::string(flag) + " " + dir.string() + ": not a directory");
    }
  }
  std::vector<fs::path> gts = ListGroundTruth(gt_root, protocol);
  if (gts.empty()) {
    return Status::NotFound("--gt " + gt_root.string() + ": no " +
                            (ReadsOcc3dLabels(protocol) ? "labels.npz" : ".npy") +
                            " files found (protocol " + std::string(ProtocolName(protocol)) +
                            " reads " + GroundTruthLayout(protocol) + ")");
  }
  return gts;
}

StatusOr<EvalFrames> PairWithPredictions(std::vector<fs::path> gts, const fs::path& gt_root,
                                         const fs::path& pred_root, bool allow_missing) {
  EvalFrames f;
  f.gts = std::move(gts);
  for (const fs::path& rel : f.gts) {
    if (std::optional<fs::path> p = FindPrediction(pred_root, rel)) {
      f.pairs.push_back({rel, *p});
    } else {
      f.missing.push_back(rel);
    }
  }
  if (!f.missing.empty() && !allow_missing) {
    return Status::NotFound(std::to_string(f.missing.size()) + " of " +
                            std::to_string(f.gts.size()) +
                            " ground-truth frames have no prediction under --pred, first: " +
                            f.missing.front().string() + " (use --allow-missing to skip them)");
  }
  if (f.pairs.empty()) {
    return Status::NotFound("evaluated 0 frames: none of the " + std::to_string(f.gts.size()) +
                            " ground-truth frames under --gt " + gt_root.string() +
                            " has a prediction under --pred " + pred_root.string() +
                            " (a prediction sits at the same relative path, e.g. " +
                            f.gts.front().string() + "); nothing was evaluated");
  }
  return f;
}

StatusOr<std::unique_ptr<nuscenes::Dataset>> LoadEvalDataset(const EvalDataset& d) {
  StatusOr<std::unique_ptr<nuscenes::Dataset>> ds = nuscenes::LoadDataset({d.dataroot, d.version});
  if (!ds.ok()) {
    return Status(ds.status().code(),
                  "--dataroot " + d.dataroot + ": " + std::string(ds.status().message()));
  }
  return ds;
}

StatusOr<std::string> MatchSamples(const nuscenes::Dataset& ds, const EvalDataset& d,
                                   Protocol protocol, EvalFrames* frames,
                                   std::map<fs::path, int>* sample_of) {
  *sample_of = SamplesOfGroundTruth(ds, frames->gts, ReadsOcc3dLabels(protocol));
  std::vector<FramePair>& pairs = frames->pairs;
  for (FramePair& p : pairs) {
    if (auto it = sample_of->find(p.gt); it != sample_of->end()) p.sample = it->second;
  }
  const size_t unknown =
      std::count_if(pairs.begin(), pairs.end(), [](const FramePair& p) { return p.sample < 0; });
  if (unknown == pairs.size()) {
    return Status::NotFound("--rollout: no ground-truth frame under --gt names a sample of " +
                            d.dataroot + " " + d.version + " (first: " + pairs.front().gt.string() +
                            "); is it the dataroot and version the labels were made from?");
  }
  // In time order within each scene, so that the rollout's cache serves the future frames.
  auto when = [&](const FramePair& p) {
    return p.sample < 0 ? std::pair{-1, -1}
                        : std::pair{ds.sample(p.sample).scene, ds.sample(p.sample).frame_index};
  };
  std::stable_sort(pairs.begin(), pairs.end(),
                   [&](const FramePair& a, const FramePair& b) { return when(a) < when(b); });
  if (unknown == 0) return std::string();
  return std::to_string(unknown) + " of " + std::to_string(pairs.size()) +
         " frames name no sample of " + d.version + "; left out of the rollout";
}

StatusOr<FrameEvalResult> EvaluateFrames(const EvalFrames& frames, const EvalRoots& roots,
                                         const RolloutInputs& rollout, JobControl* job) {
  const EvalSpec& spec = roots.spec;
  const GridSpec& grid = GridOfProtocol(spec.protocol);
  OccupancyEvaluator eval(spec, grid);
  std::optional<RolloutScorer> scorer;
  if (rollout.dataset != nullptr) {
    scorer.emplace(*rollout.dataset, rollout.sample_of, rollout.horizons, spec, grid,
                   roots.gt_root);
  }
  GroundTruthCache cache(1);
  FrameEvalResult r;
  for (const FramePair& pair : frames.pairs) {
    if (StopRequested(job)) {
      r.interrupted = true;
      break;
    }
    StatusOr<const GroundTruth*> g = cache.Get(roots.gt_root / pair.gt, spec, grid);
    if (!g.ok()) return g.status();
    StatusOr<std::vector<uint8_t>> p = ReadPrediction(pair.pred, grid, spec);
    if (!p.ok()) return p.status();
    if (Status s = eval.Add((*g)->labels, *p, (*g)->mask); !s.ok()) {
      return s.WithContext(pair.pred.string());
    }
    if (scorer && pair.sample >= 0) {
      if (Status s = scorer->Add(pair.sample, *p); !s.ok()) {
        return s.WithContext("--rollout: " + pair.pred.string());
      }
    }
    if (job != nullptr) job->Add(1);
  }
  r.metrics = eval.Result();
  if (scorer) r.rollout = scorer->Result();
  return r;
}

StatusOr<ForecastPlan> PlanForecastEval(const nuscenes::Dataset& ds, const EvalDataset& d,
                                        const std::vector<fs::path>& gts, Protocol protocol,
                                        const std::vector<int>& horizons, const fs::path& pred_root,
                                        bool allow_missing) {
  std::map<fs::path, int> sample_of = SamplesOfGroundTruth(ds, gts, ReadsOcc3dLabels(protocol));
  if (sample_of.empty()) {
    return Status::NotFound("--forecast: no ground-truth frame under --gt names a sample of " +
                            d.dataroot + " " + d.version + " (first: " + gts.front().string() +
                            "); is it the dataroot and version the labels were made from?");
  }
  ForecastPlan plan = PlanForecast(ds, sample_of, horizons);
  VISA_RETURN_IF_ERROR(FindForecastPredictions(plan, pred_root, allow_missing));
  return plan;
}

Status CheckForecastWindows(const ForecastPlan& plan) {
  if (!plan.windows.empty()) return Status::Ok();
  return Status::InvalidArgument(
      "--forecast: evaluated 0 start frames: no frame under --gt has labelled frames (and "
      "forecasts) at every horizon up to +" +
      std::to_string(plan.horizons.empty() ? 0 : plan.horizons.back()) +
      " within its scene; nothing was evaluated");
}

}  // namespace visa::trainer

#include "trainer/forecast.h"

#include <algorithm>
#include <string>

#include "trainer/eval_inputs.h"
#include "trainer/nuscenes_frames.h"

namespace visa::trainer {

namespace fs = std::filesystem;

ForecastPlan PlanForecast(const nuscenes::Dataset& ds, const std::map<fs::path, int>& sample_of,
                          std::vector<int> horizons) {
  std::sort(horizons.begin(), horizons.end());
  horizons.erase(std::unique(horizons.begin(), horizons.end()), horizons.end());
  ForecastPlan plan;
  plan.horizons = horizons;
  std::map<int, fs::path> gt_of_sample;
  for (const auto& [rel, s] : sample_of) gt_of_sample[s] = rel;
  for (const auto& [rel, t] : sample_of) {
    ++plan.candidates;
    ForecastWindow w;
    w.start = t;
    bool past_end = false, unlabelled = false;
    for (int k : horizons) {
      const int target = SampleAfter(ds, t, k);
      if (target < 0) {
        past_end = true;
        break;
      }
      auto it = gt_of_sample.find(target);
      if (it == gt_of_sample.end()) {
        unlabelled = true;
        continue;
      }
      w.targets.push_back(it->second);
    }
    if (past_end) {
      ++plan.skipped_end;
    } else if (unlabelled) {
      ++plan.skipped_no_label;
    } else {
      plan.windows.push_back(std::move(w));
    }
  }
  // Time order within each scene, so that consecutive windows share their label files.
  auto when = [&](const ForecastWindow& w) {
    return std::pair{ds.sample(w.start).scene, ds.sample(w.start).frame_index};
  };
  std::sort(plan.windows.begin(), plan.windows.end(),
            [&](const ForecastWindow& a, const ForecastWindow& b) { return when(a) < when(b); });
  return plan;
}

Status FindForecastPredictions(ForecastPlan& plan, const fs::path& pred_root, bool allow_missing) {
  std::vector<ForecastWindow> kept;
  for (ForecastWindow& w : plan.windows) {
    w.forecasts.clear();
    for (size_t h = 0; h < plan.horizons.size(); ++h) {
      const fs::path dir = pred_root / std::to_string(plan.horizons[h]);
      std::optional<fs::path> p = FindPrediction(dir, w.targets[h]);
      if (!p) {
        if (allow_missing) break;
        return Status::InvalidArgument(
            "--forecast: no prediction " + (dir / w.targets[h]).string() + " (the forecast " +
            std::to_string(plan.horizons[h]) +
            " key frames ahead sits under PRED/<k>/ at the path of the label of frame t+k; "
            "--allow-missing leaves such start frames out of every horizon)");
      }
      w.forecasts.push_back(*p);
    }
    if (w.forecasts.size() == plan.horizons.size()) {
      kept.push_back(std::move(w));
    } else {
      ++plan.skipped_no_prediction;
    }
  }
  plan.windows = std::move(kept);
  return Status::Ok();
}

StatusOr<ForecastResult> EvaluateForecast(const ForecastPlan& plan, const fs::path& gt_root,
                                          const EvalSpec& spec, const GridSpec& grid,
                                          JobControl* job) {
  std::vector<OccupancyEvaluator> evals;
  for (size_t h = 0; h < plan.horizons.size(); ++h) evals.emplace_back(spec, grid);
  GroundTruthCache cache(plan.horizons.size() + 1);
  if (job) job->SetTotal(static_cast<int64_t>(plan.windows.size()));
  ForecastResult out;
  for (const ForecastWindow& w : plan.windows) {
    if (StopRequested(job)) {
      out.interrupted = true;
      break;
    }
    for (size_t h = 0; h < plan.horizons.size(); ++h) {
      StatusOr<const GroundTruth*> g = cache.Get(gt_root / w.targets[h], spec, grid);
      if (!g.ok()) return g.status();
      StatusOr<std::vector<uint8_t>> p = ReadPrediction(w.forecasts[h], grid, spec);
      if (!p.ok()) return p.status();
      if (Status s = evals[h].Add((*g)->labels, *p, (*g)->mask); !s.ok()) {
        return Status::InvalidArgument(w.forecasts[h].string() + ": " + s.message());
      }
    }
    if (job) job->Add(1);
  }
  for (size_t h = 0; h < plan.horizons.size(); ++h) {
    HorizonMetrics r;
    r.horizon = plan.horizons[h];
    r.metrics = evals[h].Result();
    r.skipped_end = plan.skipped_end;
    r.skipped_no_label = plan.skipped_no_label;
    r.skipped_no_prediction = plan.skipped_no_prediction;
    out.horizons.push_back(std::move(r));
  }
  return out;
}

std::optional<ForecastSummary> OccWorldSummary(const std::vector<HorizonMetrics>& horizons) {
  ForecastSummary s;
  for (int k : {2, 4, 6}) {
    auto it = std::find_if(horizons.begin(), horizons.end(),
                           [&](const HorizonMetrics& h) { return h.horizon == k; });
    if (it == horizons.end() || it->metrics.frames == 0) return std::nullopt;
    s.iou += it->metrics.all.iou;
    s.miou += it->metrics.all.miou;
    s.object_miou += it->metrics.all.object_miou;
    s.rare_miou += it->metrics.all.rare_miou;
  }
  s.iou /= 3;  // the sum, then / 3, as OccWorld writes it
  s.miou /= 3;
  s.object_miou /= 3;
  s.rare_miou /= 3;
  return s;
}

}  // namespace visa::trainer

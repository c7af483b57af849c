#include <cmath>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <nlohmann/json.hpp>

#include "app/trainer_commands.h"
#include "cli/errors.h"
#include "cli/flags.h"
#include "cli/interrupt.h"
#include "cli/progress_bar.h"
#include "nuscenes/reader.h"
#include "report/line_plot.h"
#include "trainer/eval_driver.h"
#include "trainer/eval_inputs.h"
#include "trainer/eval_json.h"
#include "trainer/forecast.h"
#include "trainer/occupancy_metrics.h"

namespace visa::app {
namespace {

namespace fs = std::filesystem;
using trainer::HorizonMetrics;

std::string Cell(double v) {
  char buf[32];
  if (std::isnan(v)) return "-";
  std::snprintf(buf, sizeof buf, "%.2f", v);
  return buf;
}

constexpr char kEvalCommand[] = "visa eval";

// What every mode shares: the flags' values once checked.
struct EvalArgs {
  std::string pred, gt, method, run, json_out, plot_out, dataroot, version;
  trainer::EvalSpec spec;
  bool allow_missing = false;
};

// One table per horizon ("rollout" or "forecast"), a warning for a horizon of 0 frames.
void PrintHorizons(const std::vector<HorizonMetrics>& hs, const std::string& mode,
                   const std::string& method) {
  for (const HorizonMetrics& r : hs) {
    std::cout << "\n"
              << mode << " +" << r.horizon << " (" << Cell(0.5 * r.horizon)
              << " s): " << r.metrics.frames << " frames; skipped " << r.skipped_end
              << " at the end of a scene, " << r.skipped_no_label << " without labels";
    if (mode == "forecast") std::cout << ", " << r.skipped_no_prediction << " without forecasts";
    std::cout << "\n";
    if (r.metrics.frames == 0) {
      const std::string k = std::to_string(r.horizon);
      cli::Warn(kEvalCommand, mode + " +" + k + ": 0 frames evaluated (every frame is within " + k +
                                  " key frames of its scene's end, or t+" + k + " has no labels)");
      continue;
    }
    std::cout << trainer::FormatMetricsTable(r.metrics, method);
  }
}

// The PNG of IoU, mIoU, object and rare mIoU against the horizon in seconds.
Status PlotHorizons(const std::vector<HorizonMetrics>& hs, const EvalArgs& a,
                    const std::string& mode, std::string* plot_out) {
  std::vector<double> x;
  std::vector<report::PlotPanel> panels = {{"IoU (%)", {{a.method, {}}}},
                                           {"mIoU (%)", {{a.method, {}}}},
                                           {"object mIoU (%)", {{a.method, {}}}},
                                           {"rare mIoU (%)", {{a.method, {}}}}};
  for (const HorizonMetrics& r : hs) {
    x.push_back(0.5 * r.horizon);
    const bool none = r.metrics.frames == 0;
    const double nan = std::nan("");
    panels[0].series[0].y.push_back(none ? nan : r.metrics.all.iou);
    panels[1].series[0].y.push_back(none ? nan : r.metrics.all.miou);
    panels[2].series[0].y.push_back(none ? nan : r.metrics.all.object_miou);
    panels[3].series[0].y.push_back(none ? nan : r.metrics.all.rare_miou);
  }
  *plot_out = a.plot_out;
  if (plot_out->empty()) {
    *plot_out = a.json_out.empty()
                    ? mode + ".png"
                    : fs::path(a.json_out).replace_extension("." + mode + ".png").string();
  }
  return report::WriteLinePlots(*plot_out, "horizon (s)", x, panels);
}

int WriteJson(const nlohmann::json& j, const std::string& path) {
  std::ofstream f(path, std::ios::trunc);
  f << j.dump(2) << "\n";
  if (!f)
    return cli::Fail(kEvalCommand, "--json " + path + ": cannot write (does its directory exist?)");
  return 0;
}

void PrintForecastPlan(const trainer::ForecastPlan& plan) {
  std::cout << "forecast: " << plan.windows.size() << " of " << plan.candidates
            << " start frames scored at every horizon; left out: " << plan.skipped_end
            << " whose window runs past the scene's end (+" << plan.horizons.back() << "), "
            << plan.skipped_no_label << " with a frame t+k without labels, "
            << plan.skipped_no_prediction << " with a forecast missing\n";
}

void PrintForecastSummary(const std::optional<trainer::ForecastSummary>& summary) {
  if (summary) {
    std::cout << "\nOccWorld summary (mean of 1 s, 2 s, 3 s): IoU " << Cell(summary->iou)
              << "   mIoU " << Cell(summary->miou) << "   object mIoU "
              << Cell(summary->object_miou) << "   rare mIoU " << Cell(summary->rare_miou) << "\n";
  } else {
    std::cout << "\nOccWorld summary: needs horizons 2, 4 and 6 (1 s, 2 s, 3 s) with frames\n";
  }
}

// --forecast: the model's own forecasts under PRED/<k>/, scored with no warp.
int RunForecastEval(const EvalArgs& a, const std::vector<int>& horizons,
                    const std::vector<fs::path>& gts) {
  const trainer::EvalDataset data{a.dataroot, a.version};
  StatusOr<std::unique_ptr<nuscenes::Dataset>> ds = trainer::LoadEvalDataset(data);
  if (!ds.ok()) return cli::Fail(kEvalCommand, ds.status());
  StatusOr<trainer::ForecastPlan> plan = trainer::PlanForecastEval(
      **ds, data, gts, a.spec.protocol, horizons, a.pred, a.allow_missing);
  if (!plan.ok()) return cli::Fail(kEvalCommand, plan.status());
  PrintForecastPlan(*plan);
  if (Status s = trainer::CheckForecastWindows(*plan); !s.ok()) return cli::Fail(kEvalCommand, s);
  cli::InstallInterruptHandlers();
  cli::Progress progress("forecast", static_cast<int64_t>(plan->windows.size()));
  StatusOr<trainer::ForecastResult> r = trainer::EvaluateForecast(
      *plan, a.gt, a.spec, trainer::GridOfProtocol(a.spec.protocol), &progress);
  progress.Finish();
  if (!r.ok()) return cli::Fail(kEvalCommand, r.status());
  const bool interrupted = r->interrupted;
  if (interrupted) std::cout << "interrupted: figures over the start frames done\n";
  PrintHorizons(r->horizons, "forecast", a.method);
  std::optional<trainer::ForecastSummary> summary = trainer::OccWorldSummary(r->horizons);
  PrintForecastSummary(summary);
  std::string plot;
  if (Status s = PlotHorizons(r->horizons, a, "forecast", &plot); !s.ok()) {
    return cli::Fail(kEvalCommand, s.WithContext("--plot"));
  }
  std::cout << "forecast plot: " << plot << "\n";
  if (!a.json_out.empty()) {
    nlohmann::json j = trainer::ForecastEvalToJson(r->horizons, summary, a.method, a.run);
    if (int rc = WriteJson(j, a.json_out); rc != 0) return rc;
  }
  return interrupted ? cli::kExitInterrupted : 0;
}

// The per-frame evaluation, with the rollout's horizons when there are any.
int RunFrameEval(const EvalArgs& a, const std::vector<int>& horizons, std::vector<fs::path> gts) {
  StatusOr<trainer::EvalFrames> frames =
      trainer::PairWithPredictions(std::move(gts), a.gt, a.pred, a.allow_missing);
  if (!frames.ok()) return cli::Fail(kEvalCommand, frames.status());
  trainer::RolloutInputs rollout_in;
  std::unique_ptr<nuscenes::Dataset> dataset;
  if (!horizons.empty()) {
    const trainer::EvalDataset data{a.dataroot, a.version};
    StatusOr<std::unique_ptr<nuscenes::Dataset>> ds = trainer::LoadEvalDataset(data);
    if (!ds.ok()) return cli::Fail(kEvalCommand, ds.status());
    dataset = std::move(ds).value();
    StatusOr<std::string> warning =
        trainer::MatchSamples(*dataset, data, a.spec.protocol, &*frames, &rollout_in.sample_of);
    if (!warning.ok()) return cli::Fail(kEvalCommand, warning.status());
    if (!warning->empty()) cli::Warn(kEvalCommand, *warning);
    rollout_in.dataset = dataset.get();
    rollout_in.horizons = horizons;
  }
  cli::InstallInterruptHandlers();
  cli::Progress progress("eval", static_cast<int64_t>(frames->pairs.size()));
  StatusOr<trainer::FrameEvalResult> r =
      trainer::EvaluateFrames(*frames, {a.gt, a.spec}, rollout_in, &progress);
  if (!r.ok()) return cli::Fail(kEvalCommand, r.status());
  progress.Finish();
  const trainer::OccupancyMetrics& m = r->metrics;
  if (r->interrupted) {
    std::cout << "interrupted: metrics over the first " << m.frames << " of "
              << frames->pairs.size() << " frames\n";
  }
  if (m.frames == 0) {  // metrics of nothing would print as zeros
    return cli::Fail(kEvalCommand,
                     "evaluated 0 frames: interrupted before the first; nothing to report");
  }
  if (!frames->missing.empty()) {
    std::cout << "skipped " << frames->missing.size() << " frames without prediction\n";
  }
  std::cout << trainer::FormatMetricsTable(m, a.method);
  PrintHorizons(r->rollout, "rollout", a.method);
  if (!horizons.empty()) {
    std::string plot;
    if (Status s = PlotHorizons(r->rollout, a, "rollout", &plot); !s.ok()) {
      return cli::Fail(kEvalCommand, s.WithContext("--plot"));
    }
    std::cout << "rollout plot: " << plot << "\n";
  }
  if (!a.json_out.empty()) {
    nlohmann::json j = trainer::FrameEvalToJson(m, r->rollout, !horizons.empty(), a.method, a.run);
    if (int rc = WriteJson(j, a.json_out); rc != 0) return rc;
  }
  return r->interrupted ? cli::kExitInterrupted : 0;
}

constexpr char kHelp[] =
    "Evaluates occupancy predictions against ground truth over a split: IoU, mIoU, per-class\n"
    "IoU, object and rare mIoU, and their near-field (<= 20 m) variants, accumulated over every\n"
    "frame, exactly as the codebase a protocol is named after computes them:\n"
    "  occworld        OccWorld's own evaluation: Occ3D labels, every voxel scored (no mask),\n"
    "                  mIoU over classes 0..16, a class absent from the ground truth counts 100.\n"
    "  occ3d           the Occ3D-nuScenes challenge metric (BEVFormer-Occ, FB-OCC, ...): Occ3D\n"
    "                  labels, camera mask, mIoU over 0..16, absent classes left out (nanmean).\n"
    "  gaussianformer  GaussianFormer's MeanIoU on SurroundOcc labels: noise (0) not scored,\n"
    "                  mIoU over 1..16, a class absent from the ground truth counts 100.\n"
    "  gaussianworld   GaussianWorld's IOUEvalBatch(ignore=[0]): a ground-truth or predicted 0\n"
    "                  leaves the class IoUs, an absent class scores 0, mIoU over 1..16, geometry\n"
    "                  1..16 vs 1..16 over every voxel.\n"
    "  surroundocc     SurroundOcc's own evaluation: 0 is empty in labels and predictions (gt\n"
    "                  noise merged into empty), mIoU over 1..16 (NaN when a class is absent from\n"
    "                  both, as its np.mean), geometry gt != 0 vs pred != 0.\n"
    "A prediction in the other empty-label convention (17 under surroundocc; no 17 and mostly 0\n"
    "under the others) is refused, naming the protocol to use.\n"
    "--classes, --mask and --absent override a protocol's choices (to reproduce another table:\n"
    "e.g. --protocol occ3d --classes 1-16 for the 16 foreground classes); the printed header\n"
    "says what was used. docs/evaluation.md lists the published numbers each one reproduces.\n"
    "Ground truth: Occ3D gts/<scene>/<sample token>/labels.npz (occworld, occ3d) or SurroundOcc\n"
    "<LIDAR_TOP file>.npy (the other three), found recursively under --gt; each prediction at the\n"
    "same relative path under --pred (.npz with 'semantics', or .npy dense (200,200,16) or\n"
    "sparse (N,4)).\n"
    "Ego-motion-compensated static-world rollout (--rollout 1,2,3,4,5 with --dataroot and\n"
    "--version): each frame's prediction is moved into the grid frame of the sample k key\n"
    "frames later (0.5 s each) with the known ego poses (nearest voxel; voxels with no source\n"
    "not scored) and scored against that sample's labels. Frames without a sample t+k in their\n"
    "scene are skipped and counted.\n"
    "OccWorld-style forecasting (--forecast 1,2,3,4,5,6 with --dataroot): the model's own\n"
    "forecast of frame t+k, read from PRED/<k>/<path of t+k's label under --gt>, scored\n"
    "against t+k's labels with no warp, every voxel, on the same start frames for every\n"
    "horizon (a start frame whose window runs past its scene, or lacks a label, is left out of\n"
    "all and counted), then OccWorld's summary row: the mean of 1 s, 2 s and 3 s.\n"
    "Both print one table per horizon and write a PNG of each metric against the horizon\n"
    "(--plot).\n"
    "--json writes the figures for `visa report`, which turns several runs into mean +- std.";

}  // namespace

int RunEval(const cli::Args& args) {
  cli::FlagSet flags("visa eval", kHelp,
                     "visa eval --pred work/pred --gt data/gts --protocol occworld "
                     "--method 'OccWorld + VISA' --run seed1 --json runs/occworld_visa_1.json\n"
                     "  visa eval --pred work/pred --gt data/gts --protocol occ3d --rollout "
                     "1,2,3,4,5 --dataroot /data/nuscenes --version v1.0-trainval\n"
                     "  visa eval --pred work/forecast --gt data/gts --protocol occworld "
                     "--forecast 1,2,3,4,5,6 --dataroot /data/nuscenes --version v1.0-trainval");
  std::string pred, gt, protocol_name, method = "prediction", run, json_out, classes_text,
                                       mask_name, absent_name, rollout_text, forecast_text,
                                       dataroot, version = "v1.0-trainval", plot_out;
  bool allow_missing = false;
  flags.String("pred", &pred, "directory of predictions", true);
  flags.String("gt", &gt, "directory of ground-truth labels", true);
  const std::string protocol_names = trainer::ProtocolNames();
  flags.String("protocol", &protocol_name, protocol_names.c_str(), true);
  flags.String("classes", &classes_text,
               "the mIoU's classes, e.g. 1-16 or 0,2-10 (default: the "
               "protocol's)");
  flags.String("mask", &mask_name, "none, camera or lidar (default: the protocol's)");
  flags.String("absent", &absent_name,
               "a class absent from the ground truth: skip (left out), full (counts 100), zero "
               "(scores 0) or nan (makes the mean NaN)");
  flags.String("method", &method, "name of the row in the table");
  flags.String("run", &run, "run id or seed, recorded in --json for `visa report`");
  flags.String("json", &json_out, "also write the metrics as JSON to this file");
  flags.Bool("allow-missing", &allow_missing, "skip ground-truth frames without a prediction");
  flags.String("rollout", &rollout_text, "horizons in key frames (0.5 s each), e.g. 1,2,3,4,5");
  flags.String("forecast", &forecast_text,
               "horizons in key frames of forecasts under PRED/<k>/, e.g. 1,2,3,4,5,6");
  flags.String("dataroot", &dataroot,
               "nuScenes dataroot (the scenes and poses for --rollout "
               "and --forecast)");
  flags.String("version", &version, "nuScenes version (with --dataroot)");
  flags.String("plot", &plot_out,
               "with --rollout or --forecast: the PNG of each metric against the horizon "
               "(default: next to --json, else rollout.png / forecast.png)");
  if (int rc = flags.ParseOrExit(args); rc >= 0) return rc;

  StatusOr<trainer::EvalSpec> spec_or =
      trainer::SpecFromFlags(protocol_name, classes_text, mask_name, absent_name);
  if (!spec_or.ok()) return cli::Fail(kEvalCommand, spec_or.status(), cli::kExitUsage);
  EvalArgs a{pred, gt, method, run, json_out, plot_out, dataroot, version, *spec_or, allow_missing};
  if (!rollout_text.empty() && !forecast_text.empty()) {
    return cli::Fail(kEvalCommand,
                     "--rollout and --forecast are two modes (a warped frame-t prediction, or "
                     "the model's own forecasts under PRED/<k>/): give one",
                     cli::kExitUsage);
  }
  std::vector<int> horizons;
  const bool forecast = !forecast_text.empty();
  const std::string mode_flag = forecast ? "--forecast" : "--rollout";
  if (!rollout_text.empty() || forecast) {
    StatusOr<std::vector<int>> h =
        trainer::ParseHorizons(forecast ? forecast_text : rollout_text, mode_flag);
    if (!h.ok()) return cli::Fail(kEvalCommand, h.status(), cli::kExitUsage);
    horizons = std::move(h).value();
    if (dataroot.empty()) {
      return cli::Fail(kEvalCommand,
                       mode_flag +
                           " needs --dataroot (the nuScenes tables give the scenes and ego "
                           "poses), e.g. " +
                           mode_flag + " 1,2,3 --dataroot /data/nuscenes",
                       cli::kExitUsage);
    }
  }
  StatusOr<std::vector<fs::path>> gts = trainer::FindGroundTruth(pred, gt, a.spec.protocol);
  if (!gts.ok()) return cli::Fail(kEvalCommand, gts.status());
  if (forecast) return RunForecastEval(a, horizons, *gts);
  return RunFrameEval(a, horizons, std::move(gts).value());
}

}  // namespace visa::app

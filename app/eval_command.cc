#include <cmath>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <nlohmann/json.hpp>

#include "app/trainer_commands.h"
#include "cli/flags.h"
#include "cli/interrupt.h"
#include "cli/progress_bar.h"
#include "nuscenes/reader.h"
#include "report/line_plot.h"
#include "trainer/eval_inputs.h"
#include "trainer/eval_json.h"
#include "trainer/forecast.h"
#include "trainer/occupancy_metrics.h"
#include "trainer/rollout_scorer.h"

namespace visa::app {
namespace {

namespace fs = std::filesystem;
using trainer::GroundTruth;
using trainer::GroundTruthCache;
using trainer::HorizonMetrics;

struct FramePair {
  fs::path gt;      // under --gt
  fs::path pred;    // under --pred
  int sample = -1;  // in the dataset, with --rollout
};

std::string Cell(double v) {
  char buf[32];
  if (std::isnan(v)) return "-";
  std::snprintf(buf, sizeof buf, "%.2f", v);
  return buf;
}

int EvalFail(const std::string& what, const Status& s) {
  std::cerr << "visa eval: " << what << s.message() << "\n";
  return 1;
}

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
      std::cerr << "visa eval: warning: " << mode << " +" << r.horizon
                << ": 0 frames evaluated (every frame is within " << r.horizon
                << " key frames of its scene's end, or t+" << r.horizon << " has no labels)\n";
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
  if (!f) {
    std::cerr << "visa eval: --json " << path << ": cannot write (does its directory exist?)\n";
    return 1;
  }
  return 0;
}

StatusOr<std::unique_ptr<nuscenes::Dataset>> LoadPoses(const EvalArgs& a) {
  StatusOr<std::unique_ptr<nuscenes::Dataset>> ds = nuscenes::LoadDataset({a.dataroot, a.version});
  if (!ds.ok()) {
    return Status(ds.status().code(),
                  "--dataroot " + a.dataroot + ": " + std::string(ds.status().message()));
  }
  return ds;
}

// --forecast: the model's own forecasts under PRED/<k>/, scored with no warp.
int RunForecastEval(const EvalArgs& a, const std::vector<int>& horizons,
                    const std::vector<fs::path>& gts) {
  StatusOr<std::unique_ptr<nuscenes::Dataset>> ds = LoadPoses(a);
  if (!ds.ok()) return EvalFail("", ds.status());
  const bool occ3d = trainer::ReadsOcc3dLabels(a.spec.protocol);
  std::map<fs::path, int> sample_of = trainer::SamplesOfGroundTruth(**ds, gts, occ3d);
  if (sample_of.empty()) {
    std::cerr << "visa eval: --forecast: no ground-truth frame under --gt names a sample of "
              << a.dataroot << " " << a.version << " (first: " << gts.front().string()
              << "); is it the dataroot and version the labels were made from?\n";
    return 1;
  }
  trainer::ForecastPlan plan = trainer::PlanForecast(**ds, sample_of, horizons);
  if (Status s = trainer::FindForecastPredictions(plan, a.pred, a.allow_missing); !s.ok()) {
    return EvalFail("", s);
  }
  std::cout << "forecast: " << plan.windows.size() << " of " << plan.candidates
            << " start frames scored at every horizon; left out: " << plan.skipped_end
            << " whose window runs past the scene's end (+" << horizons.back() << "), "
            << plan.skipped_no_label << " with a frame t+k without labels, "
            << plan.skipped_no_prediction << " with a forecast missing\n";
  if (plan.windows.empty()) {
    std::cerr << "visa eval: --forecast: evaluated 0 start frames: no frame under --gt has "
                 "labelled frames (and forecasts) at every horizon up to +"
              << horizons.back() << " within its scene; nothing was evaluated\n";
    return 1;
  }
  cli::InstallInterruptHandlers();
  cli::Progress progress("forecast", static_cast<int64_t>(plan.windows.size()));
  bool interrupted = false;
  StatusOr<std::vector<HorizonMetrics>> r = trainer::EvaluateForecast(
      plan, a.gt, a.spec, trainer::GridOfProtocol(a.spec.protocol), &progress,
      [] { return cli::InterruptRequested(); }, &interrupted);
  progress.Finish();
  if (!r.ok()) return EvalFail("", r.status());
  if (interrupted) std::cout << "interrupted: figures over the start frames done\n";
  PrintHorizons(*r, "forecast", a.method);
  std::optional<trainer::ForecastSummary> summary = trainer::OccWorldSummary(*r);
  if (summary) {
    std::cout << "\nOccWorld summary (mean of 1 s, 2 s, 3 s): IoU " << Cell(summary->iou)
              << "   mIoU " << Cell(summary->miou) << "   object mIoU "
              << Cell(summary->object_miou) << "   rare mIoU " << Cell(summary->rare_miou) << "\n";
  } else {
    std::cout << "\nOccWorld summary: needs horizons 2, 4 and 6 (1 s, 2 s, 3 s) with frames\n";
  }
  std::string plot;
  if (Status s = PlotHorizons(*r, a, "forecast", &plot); !s.ok()) return EvalFail("--plot: ", s);
  std::cout << "forecast plot: " << plot << "\n";
  if (!a.json_out.empty()) {
    const trainer::OccupancyMetrics& first = r->front().metrics;
    nlohmann::json j = trainer::MetricsToJson(first, a.method, a.run);
    j["frames"] = first.frames;
    j["all"] = nullptr;
    j["near_20m"] = nullptr;
    j["forecast"] = nlohmann::json::array();
    for (const HorizonMetrics& h : *r) j["forecast"].push_back(trainer::HorizonToJson(h));
    if (summary) j["forecast_summary"] = trainer::ForecastSummaryToJson(*summary);
    if (int rc = WriteJson(j, a.json_out); rc != 0) return rc;
  }
  return interrupted ? cli::kExitInterrupted : 0;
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
  if (!spec_or.ok()) return (std::cerr << "visa eval: " << spec_or.status().message() << "\n", 2);
  EvalArgs a{pred, gt, method, run, json_out, plot_out, dataroot, version, *spec_or, allow_missing};
  const trainer::EvalSpec& spec = a.spec;
  const trainer::Protocol protocol = spec.protocol;
  if (!rollout_text.empty() && !forecast_text.empty()) {
    std::cerr << "visa eval: --rollout and --forecast are two modes (a warped frame-t prediction, "
                 "or the model's own forecasts under PRED/<k>/): give one\n";
    return 2;
  }
  std::vector<int> horizons;
  const bool forecast = !forecast_text.empty();
  const std::string mode_flag = forecast ? "--forecast" : "--rollout";
  if (!rollout_text.empty() || forecast) {
    StatusOr<std::vector<int>> h =
        trainer::ParseHorizons(forecast ? forecast_text : rollout_text, mode_flag);
    if (!h.ok()) return (std::cerr << "visa eval: " << h.status().message() << "\n", 2);
    horizons = std::move(h).value();
    if (dataroot.empty()) {
      std::cerr << "visa eval: " << mode_flag
                << " needs --dataroot (the nuScenes tables give the scenes and ego poses), e.g. "
                << mode_flag << " 1,2,3 --dataroot /data/nuscenes\n";
      return 2;
    }
  }
  for (const auto& [flag, dir] : {std::pair{"--pred", pred}, std::pair{"--gt", gt}}) {
    if (!fs::is_directory(dir)) {
      std::cerr << "visa eval: " << flag << " " << dir << ": not a directory\n";
      return 1;
    }
  }
  const trainer::GridSpec& grid = trainer::GridOfProtocol(protocol);
  std::vector<fs::path> gts = trainer::ListGroundTruth(gt, protocol);
  if (gts.empty()) {
    std::cerr << "visa eval: --gt " << gt << ": no "
              << (trainer::ReadsOcc3dLabels(protocol) ? "labels.npz" : ".npy")
              << " files found (protocol " << trainer::ProtocolName(protocol) << " reads "
              << trainer::GroundTruthLayout(protocol) << ")\n";
    return 1;
  }
  if (forecast) return RunForecastEval(a, horizons, gts);
  std::vector<FramePair> pairs;
  std::vector<fs::path> missing;
  for (const fs::path& rel : gts) {
    if (auto p = trainer::FindPrediction(pred, rel)) {
      pairs.push_back({rel, *p});
    } else {
      missing.push_back(rel);
    }
  }
  if (!missing.empty() && !allow_missing) {
    std::cerr << "visa eval: " << missing.size() << " of " << gts.size()
              << " ground-truth frames have no prediction under --pred, first: "
              << missing.front().string() << " (use --allow-missing to skip them)\n";
    return 1;
  }
  if (pairs.empty()) {
    std::cerr << "visa eval: evaluated 0 frames: none of the " << gts.size()
              << " ground-truth frames under --gt " << gt << " has a prediction under --pred "
              << pred << " (a prediction sits at the same relative path, e.g. "
              << gts.front().string() << "); nothing was evaluated\n";
    return 1;
  }

  std::unique_ptr<nuscenes::Dataset> dataset;
  std::map<fs::path, int> sample_of;
  if (!horizons.empty()) {
    StatusOr<std::unique_ptr<nuscenes::Dataset>> ds = LoadPoses(a);
    if (!ds.ok()) return EvalFail("", ds.status());
    dataset = std::move(ds).value();
    sample_of = trainer::SamplesOfGroundTruth(*dataset, gts, trainer::ReadsOcc3dLabels(protocol));
    for (FramePair& p : pairs) {
      if (auto it = sample_of.find(p.gt); it != sample_of.end()) p.sample = it->second;
    }
    const size_t unknown =
        std::count_if(pairs.begin(), pairs.end(), [](const FramePair& p) { return p.sample < 0; });
    if (unknown == pairs.size()) {
      std::cerr << "visa eval: --rollout: no ground-truth frame under --gt names a sample of "
                << dataroot << " " << version << " (first: " << pairs.front().gt.string()
                << "); is it the dataroot and version the labels were made from?\n";
      return 1;
    }
    if (unknown > 0) {
      std::cerr << "visa eval: warning: " << unknown << " of " << pairs.size()
                << " frames name no sample of " << version << "; left out of the rollout\n";
    }
    // In time order within each scene, so that the cache below serves the future frames.
    auto when = [&](const FramePair& p) {
      return p.sample < 0 ? std::pair{-1, -1}
                          : std::pair{dataset->sample(p.sample).scene,
                                      dataset->sample(p.sample).frame_index};
    };
    std::stable_sort(pairs.begin(), pairs.end(),
                     [&](const FramePair& a, const FramePair& b) { return when(a) < when(b); });
  }
  cli::InstallInterruptHandlers();
  trainer::OccupancyEvaluator eval(spec, grid);
  std::optional<trainer::RolloutScorer> rollout_scorer;
  if (!horizons.empty()) rollout_scorer.emplace(*dataset, sample_of, horizons, spec, grid, gt);
  GroundTruthCache cache(1);
  cli::Progress progress("eval", static_cast<int64_t>(pairs.size()));
  bool interrupted = false;
  for (const FramePair& pair : pairs) {
    if (cli::InterruptRequested()) {
      interrupted = true;
      break;
    }
    StatusOr<const GroundTruth*> g = cache.Get(fs::path(gt) / pair.gt, spec, grid);
    if (!g.ok()) return EvalFail("", g.status());
    StatusOr<std::vector<uint8_t>> p = trainer::ReadPrediction(pair.pred, grid, spec);
    if (!p.ok()) return EvalFail("", p.status());
    if (Status s = eval.Add((*g)->labels, *p, (*g)->mask); !s.ok()) {
      return EvalFail(pair.pred.string() + ": ", s);
    }
    if (rollout_scorer && pair.sample >= 0) {
      if (Status s = rollout_scorer->Add(pair.sample, *p); !s.ok()) {
        return EvalFail("--rollout: " + pair.pred.string() + ": ", s);
      }
    }
    progress.Add(1);
  }
  progress.Finish();
  trainer::OccupancyMetrics m = eval.Result();
  if (interrupted) {
    std::cout << "interrupted: metrics over the first " << m.frames << " of " << pairs.size()
              << " frames\n";
  }
  if (m.frames == 0) {  // metrics of nothing would print as zeros
    std::cerr << "visa eval: evaluated 0 frames: interrupted before the first; nothing to "
                 "report\n";
    return 1;
  }
  if (!missing.empty()) std::cout << "skipped " << missing.size() << " frames without prediction\n";
  std::cout << trainer::FormatMetricsTable(m, method);

  std::vector<HorizonMetrics> rollout;
  if (rollout_scorer) rollout = rollout_scorer->Result();
  PrintHorizons(rollout, "rollout", method);
  if (!horizons.empty()) {
    std::string plot;
    if (Status s = PlotHorizons(rollout, a, "rollout", &plot); !s.ok())
      return EvalFail("--plot: ", s);
    std::cout << "rollout plot: " << plot << "\n";
  }
  if (!json_out.empty()) {
    nlohmann::json j = trainer::MetricsToJson(m, method, run);
    if (!horizons.empty()) {
      j["rollout"] = nlohmann::json::array();
      for (const HorizonMetrics& h : rollout) j["rollout"].push_back(trainer::HorizonToJson(h));
    }
    if (int rc = WriteJson(j, json_out); rc != 0) return rc;
  }
  return interrupted ? cli::kExitInterrupted : 0;
}

}  // namespace visa::app

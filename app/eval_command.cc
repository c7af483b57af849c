#include <algorithm>
#include <cmath>
#include <deque>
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
#include "trainer/eval_json.h"
#include "trainer/nuscenes_frames.h"
#include "trainer/occupancy_labels.h"
#include "trainer/occupancy_metrics.h"
#include "trainer/rollout.h"

namespace visa::app {
namespace {

namespace fs = std::filesystem;

// Ground truth in Occ3D's layout (gts/<scene>/<sample token>/labels.npz, with masks) for the
// occworld and occ3d protocols; SurroundOcc's (<LIDAR_TOP file>.npy, no masks) otherwise.
bool Occ3dLayout(trainer::Protocol p) { return p != trainer::Protocol::kSurroundOcc; }

// A prediction: .npz with 'semantics', or .npy dense (200,200,16) or sparse (N,4).
StatusOr<std::vector<uint8_t>> ReadPrediction(const fs::path& path, const trainer::GridSpec& grid) {
  if (path.extension() == ".npz") {
    StatusOr<trainer::Occ3dLabels> l =
        trainer::ReadOcc3dLabels(path.string(), /*require_masks=*/false);
    if (!l.ok()) return l.status();
    return std::move(l->semantics);
  }
  return trainer::ReadSurroundOccLabels(path.string(), grid);
}

// The prediction file for a ground-truth file: the same relative path, or the same with the
// other extension (.npz <-> .npy).
std::optional<fs::path> FindPrediction(const fs::path& pred_root, const fs::path& rel) {
  fs::path p = pred_root / rel;
  if (fs::exists(p)) return p;
  fs::path q = p;
  q.replace_extension(p.extension() == ".npz" ? ".npy" : ".npz");
  if (fs::exists(q)) return q;
  return std::nullopt;
}

// One ground-truth frame: the labels and the mask the spec asks for (empty when none).
struct GroundTruth {
  std::vector<uint8_t> labels, mask;
};

StatusOr<GroundTruth> ReadGroundTruth(const fs::path& path, const trainer::EvalSpec& spec,
                                      const trainer::GridSpec& grid) {
  GroundTruth g;
  if (Occ3dLayout(spec.protocol)) {
    StatusOr<trainer::Occ3dLabels> l = trainer::ReadOcc3dLabels(path.string());
    if (!l.ok()) return l.status();
    g.labels = std::move(l->semantics);
    if (spec.mask == trainer::EvalMask::kCamera) g.mask = std::move(l->mask_camera);
    if (spec.mask == trainer::EvalMask::kLidar) g.mask = std::move(l->mask_lidar);
    return g;
  }
  StatusOr<std::vector<uint8_t>> l = trainer::ReadSurroundOccLabels(path.string(), grid);
  if (!l.ok()) return l.status();
  g.labels = std::move(l).value();
  return g;
}

// The last few ground-truth frames read, so that a rollout in time order reads each label file
// once: frame t reads t+1..t+K, which frame t+1 then finds here.
class GroundTruthCache {
 public:
  explicit GroundTruthCache(size_t capacity) : capacity_(capacity) {}

  StatusOr<const GroundTruth*> Get(const fs::path& path, const trainer::EvalSpec& spec,
                                   const trainer::GridSpec& grid) {
    for (const auto& [p, g] : entries_) {
      if (p == path) return g.get();
    }
    StatusOr<GroundTruth> g = ReadGroundTruth(path, spec, grid);
    if (!g.ok()) return g.status();
    if (entries_.size() >= capacity_) entries_.pop_front();
    entries_.emplace_back(path, std::make_unique<GroundTruth>(std::move(g).value()));
    return entries_.back().second.get();
  }

 private:
  size_t capacity_;
  std::deque<std::pair<fs::path, std::unique_ptr<GroundTruth>>> entries_;
};

struct FramePair {
  fs::path gt;      // under --gt
  fs::path pred;    // under --pred
  int sample = -1;  // in the dataset, with --rollout
};

// Rollout results of one horizon.
struct HorizonResult {
  int horizon = 0;
  trainer::OccupancyMetrics metrics;
  int64_t skipped_end = 0;       // no sample t+k in the scene
  int64_t skipped_no_label = 0;  // sample t+k has no ground-truth file under --gt
};

// The dataset sample of each ground-truth file: Occ3D names the sample token as the file's
// directory; SurroundOcc names the LIDAR_TOP file (<basename>.npy).
std::map<fs::path, int> SamplesOfGroundTruth(const nuscenes::Dataset& ds,
                                             const std::vector<fs::path>& gts, bool occ3d) {
  std::map<std::string, int> by_key;
  for (int s = 0; s < static_cast<int>(ds.samples().size()); ++s) {
    const nuscenes::Sample& sample = ds.sample(s);
    if (occ3d) {
      by_key[sample.token.Hex()] = s;
    } else if (sample.lidar >= 0) {
      by_key[fs::path(ds.data(sample.lidar).filename).filename().string()] = s;
    }
  }
  std::map<fs::path, int> out;
  for (const fs::path& rel : gts) {
    std::string key =
        occ3d ? rel.parent_path().filename().string() : rel.filename().replace_extension().string();
    if (auto it = by_key.find(key); it != by_key.end()) out[rel] = it->second;
  }
  return out;
}

std::string Cell(double v) {
  char buf[32];
  if (std::isnan(v)) return "-";
  std::snprintf(buf, sizeof buf, "%.2f", v);
  return buf;
}

constexpr char kHelp[] =
    "Evaluates occupancy predictions against ground truth over a split: IoU, mIoU, per-class\n"
    "IoU, object and rare mIoU, and their near-field (<= 20 m) variants, accumulated over every\n"
    "frame, exactly as the codebase a protocol is named after computes them:\n"
    "  occworld     OccWorld's own evaluation: Occ3D labels, every voxel scored (no mask),\n"
    "               mIoU over classes 0..16, a class absent from the ground truth counts 100.\n"
    "  occ3d        the Occ3D-nuScenes challenge metric (BEVFormer-Occ, FB-OCC, ...): Occ3D\n"
    "               labels, camera mask, mIoU over 0..16, absent classes left out (nanmean).\n"
    "  surroundocc  GaussianFormer / GaussianWorld on SurroundOcc labels: noise (0) not scored,\n"
    "               mIoU over 1..16, a class absent from the ground truth counts 100.\n"
    "--classes, --mask and --absent override a protocol's choices (to reproduce another table:\n"
    "e.g. --protocol occ3d --classes 1-16 for the 16 foreground classes); the printed header\n"
    "says what was used. docs/evaluation.md lists the published numbers each one reproduces.\n"
    "Ground truth: Occ3D gts/<scene>/<sample token>/labels.npz (occworld, occ3d) or SurroundOcc\n"
    "<LIDAR_TOP file>.npy (surroundocc), found recursively under --gt; each prediction at the\n"
    "same relative path under --pred (.npz with 'semantics', or .npy dense (200,200,16) or\n"
    "sparse (N,4)).\n"
    "World-state rollout (--rollout 1,2,3,4,5 with --dataroot and --version): each frame's\n"
    "prediction is moved into the grid frame of the sample k key frames later (0.5 s each) with\n"
    "the known ego poses (nearest voxel; voxels with no source not scored) and scored against\n"
    "that sample's labels; one table per horizon and a PNG of each metric against the horizon\n"
    "(--plot). Frames without a sample t+k in their scene are skipped and counted.\n"
    "--json writes the figures for `visa report`, which turns several runs into mean +- std.";

}  // namespace

int RunEval(const cli::Args& args) {
  cli::FlagSet flags("visa eval", kHelp,
                     "visa eval --pred work/pred --gt data/gts --protocol occworld "
                     "--method 'OccWorld + VISA' --run seed1 --json runs/occworld_visa_1.json\n"
                     "  visa eval --pred work/pred --gt data/gts --protocol occ3d --rollout "
                     "1,2,3,4,5 --dataroot /data/nuscenes --version v1.0-trainval");
  std::string pred, gt, protocol_name, method = "prediction", run, json_out, classes_text,
                                       mask_name, absent_name, rollout_text, dataroot,
                                       version = "v1.0-trainval", plot_out;
  bool allow_missing = false;
  flags.String("pred", &pred, "directory of predictions", true);
  flags.String("gt", &gt, "directory of ground-truth labels", true);
  flags.String("protocol", &protocol_name, "occworld, occ3d or surroundocc", true);
  flags.String("classes", &classes_text,
               "the mIoU's classes, e.g. 1-16 or 0,2-10 (default: the "
               "protocol's)");
  flags.String("mask", &mask_name, "none, camera or lidar (default: the protocol's)");
  flags.String("absent", &absent_name,
               "a class absent from the ground truth: skip (left out) or full (counts 100)");
  flags.String("method", &method, "name of the row in the table");
  flags.String("run", &run, "run id or seed, recorded in --json for `visa report`");
  flags.String("json", &json_out, "also write the metrics as JSON to this file");
  flags.Bool("allow-missing", &allow_missing, "skip ground-truth frames without a prediction");
  flags.String("rollout", &rollout_text, "horizons in key frames (0.5 s each), e.g. 1,2,3,4,5");
  flags.String("dataroot", &dataroot, "nuScenes dataroot (poses for --rollout)");
  flags.String("version", &version, "nuScenes version (with --dataroot)");
  flags.String("plot", &plot_out,
               "with --rollout: the PNG of each metric against the horizon "
               "(default: next to --json, else rollout.png)");
  if (int rc = flags.ParseOrExit(args); rc >= 0) return rc;

  std::optional<trainer::Protocol> protocol = trainer::ProtocolFromName(protocol_name);
  if (!protocol) {
    std::cerr << "visa eval: --protocol: expected occworld, occ3d or surroundocc, got '"
              << protocol_name << "'\n";
    return 2;
  }
  trainer::EvalSpec spec = trainer::SpecFor(*protocol);
  if (!classes_text.empty()) {
    StatusOr<std::vector<int>> c = trainer::ParseClassList(classes_text);
    if (!c.ok()) {
      std::cerr << "visa eval: --classes: " << c.status().message() << "\n";
      return 2;
    }
    spec.miou_classes = std::move(c).value();
  }
  if (!mask_name.empty()) {
    std::optional<trainer::EvalMask> m = trainer::EvalMaskFromName(mask_name);
    if (!m) {
      std::cerr << "visa eval: --mask: expected none, camera or lidar, got '" << mask_name << "'\n";
      return 2;
    }
    spec.mask = *m;
  }
  if (!absent_name.empty()) {
    std::optional<trainer::AbsentClass> a = trainer::AbsentClassFromName(absent_name);
    if (!a) {
      std::cerr << "visa eval: --absent: expected skip or full, got '" << absent_name << "'\n";
      return 2;
    }
    spec.absent = *a;
  }
  if (!Occ3dLayout(*protocol) && spec.mask != trainer::EvalMask::kNone) {
    std::cerr << "visa eval: --mask " << trainer::EvalMaskName(spec.mask)
              << ": SurroundOcc labels carry no camera or lidar mask; use --mask none, or an "
                 "Occ3D protocol (occworld, occ3d) for Occ3D labels\n";
    return 2;
  }
  std::vector<int> horizons;
  if (!rollout_text.empty()) {
    for (const std::string& h : cli::SplitList(rollout_text)) {
      char* end = nullptr;
      long v = std::strtol(h.c_str(), &end, 10);
      if (end == h.c_str() || *end != '\0' || v < 1 || v > 40) {
        std::cerr << "visa eval: --rollout: '" << h
                  << "' is not a horizon in key frames (1..40; 1 = 0.5 s)\n";
        return 2;
      }
      horizons.push_back(static_cast<int>(v));
    }
    std::sort(horizons.begin(), horizons.end());
    horizons.erase(std::unique(horizons.begin(), horizons.end()), horizons.end());
    if (horizons.empty() || dataroot.empty()) {
      std::cerr << "visa eval: --rollout needs horizons and --dataroot (the nuScenes tables "
                   "give the ego poses), e.g. --rollout 1,2,3 --dataroot /data/nuscenes\n";
      return 2;
    }
  }
  for (const auto& [flag, dir] : {std::pair{"--pred", pred}, std::pair{"--gt", gt}}) {
    if (!fs::is_directory(dir)) {
      std::cerr << "visa eval: " << flag << " " << dir << ": not a directory\n";
      return 1;
    }
  }
  const trainer::GridSpec& grid =
      Occ3dLayout(*protocol) ? trainer::Occ3dGrid() : trainer::SurroundOccGrid();

  std::vector<fs::path> gts;
  for (const auto& e : fs::recursive_directory_iterator(gt)) {
    if (!e.is_regular_file()) continue;
    const fs::path& p = e.path();
    bool want = Occ3dLayout(*protocol) ? p.filename() == "labels.npz" : p.extension() == ".npy";
    if (want) gts.push_back(fs::relative(p, gt));
  }
  std::sort(gts.begin(), gts.end());
  if (gts.empty()) {
    std::cerr << "visa eval: --gt " << gt << ": no "
              << (Occ3dLayout(*protocol) ? "labels.npz" : ".npy") << " files found (protocol "
              << trainer::ProtocolName(*protocol) << " reads "
              << (Occ3dLayout(*protocol) ? "Occ3D gts/<scene>/<sample>/labels.npz"
                                         : "SurroundOcc <LIDAR_TOP file>.npy")
              << ")\n";
    return 1;
  }
  std::vector<FramePair> pairs;
  std::vector<fs::path> missing;
  for (const fs::path& rel : gts) {
    if (auto p = FindPrediction(pred, rel)) {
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
    StatusOr<std::unique_ptr<nuscenes::Dataset>> ds = nuscenes::LoadDataset({dataroot, version});
    if (!ds.ok()) {
      std::cerr << "visa eval: --dataroot " << dataroot << ": " << ds.status().message() << "\n";
      return 1;
    }
    dataset = std::move(ds).value();
    sample_of = SamplesOfGroundTruth(*dataset, gts, Occ3dLayout(*protocol));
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
  std::map<int, fs::path> gt_of_sample;
  for (const auto& [rel, s] : sample_of) gt_of_sample[s] = rel;

  cli::InstallInterruptHandlers();
  trainer::OccupancyEvaluator eval(spec, grid);
  std::vector<HorizonResult> rollout(horizons.size());
  std::vector<trainer::OccupancyEvaluator> rollout_eval;
  for (size_t h = 0; h < horizons.size(); ++h) {
    rollout[h].horizon = horizons[h];
    rollout_eval.emplace_back(spec, grid);
  }
  GroundTruthCache cache(horizons.empty() ? 1 : static_cast<size_t>(horizons.back()) + 2);
  cli::Progress progress("eval", static_cast<int64_t>(pairs.size()));
  bool interrupted = false;
  auto fail = [](const std::string& what, const Status& s) {
    std::cerr << "visa eval: " << what << s.message() << "\n";
    return 1;
  };
  for (const FramePair& pair : pairs) {
    if (cli::InterruptRequested()) {
      interrupted = true;
      break;
    }
    StatusOr<const GroundTruth*> g = cache.Get(fs::path(gt) / pair.gt, spec, grid);
    if (!g.ok()) return fail("", g.status());
    StatusOr<std::vector<uint8_t>> p = ReadPrediction(pair.pred, grid);
    if (!p.ok()) return fail("", p.status());
    if (Status s = eval.Add((*g)->labels, *p, (*g)->mask); !s.ok()) {
      return fail(pair.pred.string() + ": ", s);
    }
    for (size_t h = 0; h < horizons.size() && pair.sample >= 0; ++h) {
      const int target = trainer::SampleAfter(*dataset, pair.sample, horizons[h]);
      if (target < 0) {
        ++rollout[h].skipped_end;
        continue;
      }
      auto it = gt_of_sample.find(target);
      if (it == gt_of_sample.end()) {
        ++rollout[h].skipped_no_label;
        continue;
      }
      StatusOr<nuscenes::Pose> from = trainer::GridPoseAt(*dataset, pair.sample, grid.frame);
      StatusOr<nuscenes::Pose> to = trainer::GridPoseAt(*dataset, target, grid.frame);
      if (!from.ok()) return fail("--rollout: ", from.status());
      if (!to.ok()) return fail("--rollout: ", to.status());
      StatusOr<const GroundTruth*> future = cache.Get(fs::path(gt) / it->second, spec, grid);
      if (!future.ok()) return fail("", future.status());
      trainer::WarpedGrid w = trainer::WarpToFrame(*p, grid, trainer::TargetToSource(*to, *from));
      if (Status s = rollout_eval[h].Add((*future)->labels, w.labels, (*future)->mask, w.scored);
          !s.ok()) {
        return fail(pair.pred.string() + ": ", s);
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

  nlohmann::json rollout_json = nlohmann::json::array();
  for (size_t h = 0; h < horizons.size(); ++h) {
    rollout[h].metrics = rollout_eval[h].Result();
    const HorizonResult& r = rollout[h];
    std::cout << "\nrollout +" << r.horizon << " (" << Cell(0.5 * r.horizon)
              << " s): " << r.metrics.frames << " frames; skipped " << r.skipped_end
              << " at the end of a scene, " << r.skipped_no_label << " without labels at t+"
              << r.horizon << "\n";
    if (r.metrics.frames == 0) {
      std::cerr << "visa eval: warning: rollout +" << r.horizon
                << ": 0 frames evaluated (every frame is within " << r.horizon
                << " key frames of its scene's end, or t+" << r.horizon << " has no labels)\n";
      continue;
    }
    std::cout << trainer::FormatMetricsTable(r.metrics, method);
    nlohmann::json j = trainer::MetricsToJson(r.metrics, method, run);
    rollout_json.push_back({{"horizon", r.horizon},
                            {"seconds", 0.5 * r.horizon},
                            {"frames", r.metrics.frames},
                            {"skipped_end_of_scene", r.skipped_end},
                            {"skipped_no_label", r.skipped_no_label},
                            {"all", j["all"]},
                            {"near_20m", j["near_20m"]}});
  }
  if (!horizons.empty()) {
    std::vector<double> x;
    std::vector<report::PlotPanel> panels = {{"IoU (%)", {{method, {}}}},
                                             {"mIoU (%)", {{method, {}}}},
                                             {"object mIoU (%)", {{method, {}}}},
                                             {"rare mIoU (%)", {{method, {}}}}};
    for (const HorizonResult& r : rollout) {
      x.push_back(0.5 * r.horizon);
      const bool none = r.metrics.frames == 0;
      const double nan = std::nan("");
      panels[0].series[0].y.push_back(none ? nan : r.metrics.all.iou);
      panels[1].series[0].y.push_back(none ? nan : r.metrics.all.miou);
      panels[2].series[0].y.push_back(none ? nan : r.metrics.all.object_miou);
      panels[3].series[0].y.push_back(none ? nan : r.metrics.all.rare_miou);
    }
    if (plot_out.empty()) {
      plot_out = json_out.empty() ? "rollout.png"
                                  : fs::path(json_out).replace_extension(".rollout.png").string();
    }
    if (Status s = report::WriteLinePlots(plot_out, "horizon (s)", x, panels); !s.ok()) {
      return fail("--plot: ", s);
    }
    std::cout << "rollout plot: " << plot_out << "\n";
  }
  if (!json_out.empty()) {
    nlohmann::json j = trainer::MetricsToJson(m, method, run);
    if (!horizons.empty()) j["rollout"] = rollout_json;
    std::ofstream f(json_out, std::ios::trunc);
    f << j.dump(2) << "\n";
    if (!f) {
      std::cerr << "visa eval: --json " << json_out << ": cannot write (does its directory "
                << "exist?)\n";
      return 1;
    }
  }
  return interrupted ? cli::kExitInterrupted : 0;
}

}  // namespace visa::app

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <nlohmann/json.hpp>

#include "client/flags.h"
#include "client/interrupt.h"
#include "client/progress.h"
#include "trainer/commands.h"
#include "trainer/occupancy_labels.h"
#include "trainer/occupancy_metrics.h"

namespace visa::trainer {
namespace {

namespace fs = std::filesystem;

// A prediction: .npz with 'semantics', or .npy dense (200,200,16) or sparse (N,4).
StatusOr<std::vector<uint8_t>> ReadPrediction(const fs::path& path, const GridSpec& grid) {
  if (path.extension() == ".npz") {
    StatusOr<Occ3dLabels> l = ReadOcc3dLabels(path.string(), /*require_masks=*/false);
    if (!l.ok()) return l.status();
    return std::move(l->semantics);
  }
  return ReadSurroundOccLabels(path.string(), grid);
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

nlohmann::json SetToJson(const MetricSet& s, Protocol p) {
  auto num = [](double v) { return std::isnan(v) ? nlohmann::json(nullptr) : nlohmann::json(v); };
  nlohmann::json classes = nlohmann::json::object();
  for (int c : MiouClasses(p)) classes[std::string(OccupancyClassName(c))] = num(s.class_iou[c]);
  return {{"iou", num(s.iou)},
          {"miou", num(s.miou)},
          {"object_miou", num(s.object_miou)},
          {"rare_miou", num(s.rare_miou)},
          {"class_iou", classes},
          {"voxels", s.voxels}};
}

}  // namespace

int RunEval(const cli::Args& args) {
  cli::FlagSet flags(
      "visa eval",
      "Evaluates occupancy predictions against ground truth over a split: IoU, mIoU, per-class\n"
      "IoU, object and rare mIoU, and their near-field (<= 20 m) variants, accumulated over every\n"
      "frame. Ground truth: Occ3D gts/<scene>/<sample>/labels.npz (occ3d) or SurroundOcc .npy\n"
      "(surroundocc), found recursively under --gt; each prediction at the same relative path\n"
      "under --pred (.npz with 'semantics', or .npy dense (200,200,16) or sparse (N,4)).",
      "visa eval --pred work/pred --gt data/gts --protocol occ3d --method 'OccWorld + VISA'");
  std::string pred, gt, protocol_name, method = "prediction", json_out;
  bool allow_missing = false;
  flags.String("pred", &pred, "directory of predictions", true);
  flags.String("gt", &gt, "directory of ground-truth labels", true);
  flags.String("protocol", &protocol_name, "surroundocc or occ3d", true);
  flags.String("method", &method, "name of the row in the table");
  flags.String("json", &json_out, "also write the metrics as JSON to this file");
  flags.Bool("allow-missing", &allow_missing, "skip ground-truth frames without a prediction");
  if (int rc = flags.ParseOrExit(args); rc >= 0) return rc;
  std::optional<Protocol> protocol = ProtocolFromName(protocol_name);
  if (!protocol) {
    std::cerr << "visa eval: --protocol: expected surroundocc or occ3d, got '" << protocol_name
              << "'\n";
    return 2;
  }
  for (const auto& [flag, dir] : {std::pair{"--pred", pred}, std::pair{"--gt", gt}}) {
    if (!fs::is_directory(dir)) {
      std::cerr << "visa eval: " << flag << " " << dir << ": not a directory\n";
      return 1;
    }
  }
  const GridSpec& grid = *protocol == Protocol::kOcc3d ? Occ3dGrid() : SurroundOccGrid();

  std::vector<fs::path> gts;
  for (const auto& e : fs::recursive_directory_iterator(gt)) {
    if (!e.is_regular_file()) continue;
    const fs::path& p = e.path();
    bool want =
        *protocol == Protocol::kOcc3d ? p.filename() == "labels.npz" : p.extension() == ".npy";
    if (want) gts.push_back(fs::relative(p, gt));
  }
  std::sort(gts.begin(), gts.end());
  if (gts.empty()) {
    std::cerr << "visa eval: --gt " << gt << ": no "
              << (*protocol == Protocol::kOcc3d ? "labels.npz" : ".npy") << " files found\n";
    return 1;
  }
  std::vector<std::pair<fs::path, fs::path>> pairs;
  std::vector<fs::path> missing;
  for (const fs::path& rel : gts) {
    if (auto p = FindPrediction(pred, rel)) {
      pairs.emplace_back(fs::path(gt) / rel, *p);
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

  cli::InstallInterruptHandlers();
  OccupancyEvaluator eval(*protocol, grid);
  cli::Progress progress("eval", static_cast<int64_t>(pairs.size()));
  bool interrupted = false;
  for (const auto& [gt_path, pred_path] : pairs) {
    if (cli::InterruptRequested()) {
      interrupted = true;
      break;
    }
    std::vector<uint8_t> g, mask;
    if (*protocol == Protocol::kOcc3d) {
      StatusOr<Occ3dLabels> l = ReadOcc3dLabels(gt_path.string());
      if (!l.ok()) {
        std::cerr << "visa eval: " << l.status().message() << "\n";
        return 1;
      }
      g = std::move(l->semantics);
      mask = std::move(l->mask_camera);
    } else {
      StatusOr<std::vector<uint8_t>> l = ReadSurroundOccLabels(gt_path.string(), grid);
      if (!l.ok()) {
        std::cerr << "visa eval: " << l.status().message() << "\n";
        return 1;
      }
      g = std::move(l).value();
    }
    StatusOr<std::vector<uint8_t>> p = ReadPrediction(pred_path, grid);
    if (!p.ok()) {
      std::cerr << "visa eval: " << p.status().message() << "\n";
      return 1;
    }
    if (Status s = eval.Add(g, *p, mask); !s.ok()) {
      std::cerr << "visa eval: " << pred_path.string() << ": " << s.message() << "\n";
      return 1;
    }
    progress.Add(1);
  }
  progress.Finish();
  OccupancyMetrics m = eval.Result();
  if (m.frames == 0) {  // metrics of nothing would print as zeros
    std::cerr << "visa eval: evaluated 0 frames: "
              << (interrupted ? std::string("interrupted before the first frame")
                              : "none of the " + std::to_string(gts.size()) +
                                    " ground-truth frames under --gt has a prediction under "
                                    "--pred (--allow-missing skipped them all; first: " +
                                    missing.front().string() + ")")
              << "\n";
    return 1;
  }
  if (interrupted) {
    std::cout << "interrupted: metrics over the first " << m.frames << " of " << pairs.size()
              << " frames\n";
  }
  if (!missing.empty()) std::cout << "skipped " << missing.size() << " frames without prediction\n";
  std::cout << FormatMetricsTable(m, method);
  if (!json_out.empty()) {
    nlohmann::json j = {{"protocol", ProtocolName(m.protocol)},
                        {"method", method},
                        {"frames", m.frames},
                        {"all", SetToJson(m.all, m.protocol)},
                        {"near_20m", SetToJson(m.near, m.protocol)}};
    std::ofstream f(json_out, std::ios::trunc);
    f << j.dump(2) << "\n";
    if (!f) {
      std::cerr << "visa eval: --json " << json_out << ": cannot write\n";
      return 1;
    }
  }
  return interrupted ? 130 : 0;
}

}  // namespace visa::trainer

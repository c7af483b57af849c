// visa_train_demo: the trainer demo (app/train_demo.h) on a nuScenes-format dataroot with
// Occ3D labels, e.g. the synthetic dataset of tests/tooling:
//   visa_gen_dataset --out /tmp/synth && visa_train_demo --dataroot /tmp/synth
#include <filesystem>
#include <fstream>
#include <iostream>

#include "app/train_demo.h"
#include "cli/errors.h"
#include "cli/flags.h"
#include "trainer/eval_json.h"

int main(int argc, char** argv) {
  visa::cli::FlagSet flags(
      "visa_train_demo",
      "Trains a tiny per-voxel head (linear, 18 classes) with and without VISA on a nuScenes-\n"
      "format dataset with Occ3D labels, and prints both metric tables (OccWorld protocol). The\n"
      "head's input is simulated (label embedding + noise); audits are a JSONL export or a\n"
      "synthetic teacher.",
      "visa_train_demo --dataroot /tmp/synth --epochs 4");
  visa::app::DemoOptions o;
  int64_t epochs = o.epochs, seed = static_cast<int64_t>(o.seed);
  flags.String("dataroot", &o.dataroot, "nuScenes dataroot (tables in <dataroot>/<version>)", true);
  flags.String("version", &o.version, "table version folder");
  flags.String("gts", &o.gts, "Occ3D gts/ directory (default <dataroot>/gts)");
  flags.String("audits", &o.audits_jsonl, "audit export (JSONL); default: synthetic teacher");
  flags.String("tracks", &o.tracks,
               "a tracking submission whose boxes take the place of the annotations (audits of "
               "`visa extract --tracks` crops; docs/tracks.md)");
  flags.String("work", &o.work_dir, "where the synthetic audits are written (default dataroot)");
  flags.Int("epochs", &epochs, "training epochs");
  flags.Double("noise", &o.feature_noise, "feature noise (standard deviation)");
  flags.Int("seed", &seed, "seed of features, teacher and sampling");
  std::string json_dir;
  flags.String("json-dir", &json_dir,
               "also write each row as `visa eval --json` does (head.json, head_visa.json), for "
               "`visa report`");
  std::vector<std::string> args(argv + 1, argv + argc);
  if (int rc = flags.ParseOrExit(args); rc >= 0) return rc;
  if (epochs < 1 || epochs > 1000) {
    return visa::cli::Fail("visa_train_demo", "--epochs: expected 1..1000", visa::cli::kExitUsage);
  }
  o.epochs = static_cast<int>(epochs);
  o.seed = static_cast<uint64_t>(seed);
  visa::StatusOr<visa::app::DemoReport> r = visa::app::RunTrainDemo(o, std::cout);
  if (!r.ok()) return visa::cli::Fail("visa_train_demo", r.status());
  if (!json_dir.empty()) {
    std::error_code ec;
    std::filesystem::create_directories(json_dir, ec);
    const std::string run = "seed" + std::to_string(o.seed);
    for (const auto& [file, row] :
         {std::pair{"head.json", &r->baseline}, {"head_visa.json", &r->visa}}) {
      std::ofstream f(std::filesystem::path(json_dir) / file, std::ios::trunc);
      f << visa::trainer::MetricsToJson(row->metrics, row->name, run).dump(2) << "\n";
      if (!f) {
        return visa::cli::Fail("visa_train_demo",
                               "--json-dir " + json_dir + ": cannot write " + file);
      }
    }
  }
  return 0;
}

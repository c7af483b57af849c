// visa_noisy_detections: a deterministic noisy detector over a (synthetic) dataset's ground
// truth, written as a nuScenes detection submission (sim/noisy_detections.h).
#include <filesystem>
#include <iostream>

#include "cli/flags.h"
#include "nuscenes/reader.h"
#include "nuscenes/splits.h"
#include "sim/noisy_detections.h"

int main(int argc, char** argv) {
  std::string dataroot, version = "v1.0-trainval", split, out;
  visa::sim::NoiseOptions o;
  int64_t seed = static_cast<int64_t>(o.seed);
  visa::cli::FlagSet flags(
      "visa_noisy_detections",
      "Writes a detector's results.json (the nuScenes detection submission) made from a "
      "dataset's ground-truth boxes with the errors a detector makes, each at its own rate: "
      "centre, size and yaw noise, velocity noise, missed boxes, false boxes, class "
      "confusions. Deterministic by seed.",
      "visa_noisy_detections --dataroot /tmp/nus --split val --out results.json "
      "--center-sigma 0.3 --miss-rate 0.1 --false-positives 1 --confusion-rate 0.05");
  flags.String("dataroot", &dataroot, "nuScenes dataroot (holds <version>/)", true);
  flags.String("version", &version, "table version");
  flags.String("split", &split, "train, val, ... (devkit lists); default: every scene");
  flags.String("out", &out, "the detection submission to write", true);
  flags.Double("center-sigma", &o.centre_sigma_m, "centre noise, metres (x, y; z half)");
  flags.Double("size-sigma", &o.size_sigma, "relative size noise (each extent x (1 + N(0, s)))");
  flags.Double("yaw-sigma", &o.yaw_sigma_rad, "heading noise, radians");
  flags.Double("velocity-sigma", &o.velocity_sigma, "velocity noise, m/s");
  flags.Double("miss-rate", &o.miss_rate, "share of boxes not detected");
  flags.Double("false-positives", &o.false_positives, "mean false boxes per sample");
  flags.Double("confusion-rate", &o.confusion_rate, "share of boxes given a neighbouring class");
  flags.Int("seed", &seed, "random seed");
  std::vector<std::string> args(argv + 1, argv + argc);
  if (int rc = flags.ParseOrExit(args); rc >= 0) return rc;
  o.seed = static_cast<uint64_t>(seed);
  auto fail = [](const std::string& m, int rc = 1) {
    std::cerr << "visa_noisy_detections: " << m << "\n";
    return rc;
  };
  if (visa::Status s = visa::sim::CheckNoiseOptions(o); !s.ok()) return fail(s.message(), 2);
  visa::nuscenes::LoadOptions lo(dataroot, version);
  if (!split.empty()) {
    auto scenes = visa::nuscenes::SplitScenes(split, version);
    if (!scenes.ok()) return fail("--split: " + scenes.status().message(), 2);
    lo.scene_names = *scenes;
    lo.skip_missing_scenes = true;
  }
  auto ds = visa::nuscenes::LoadDataset(lo);
  if (!ds.ok()) return fail(ds.status().message());
  if ((*ds)->samples().empty()) return fail("no sample in the loaded scenes");
  visa::sim::NoiseStats st;
  const visa::tracks::Submission d = visa::sim::NoisyDetections(**ds, o, &st);
  if (visa::Status s = visa::tracks::WriteSubmission(d, **ds, out); !s.ok()) {
    return fail(s.message());
  }
  std::cout << "wrote " << out << ": " << st.detections << " detections over "
            << (*ds)->samples().size() << " samples (" << st.ground_truth << " ground-truth boxes, "
            << st.missed << " missed, " << st.confused << " confused, " << st.false_positives
            << " false)\n";
  return 0;
}

#include "app/track_command.h"

#include <filesystem>
#include <iostream>
#include <sstream>

#include "cli/errors.h"
#include "cli/flags.h"
#include "cli/progress_bar.h"
#include "core/suggest.h"
#include "nuscenes/reader.h"
#include "nuscenes/splits.h"
#include "tracks/submission.h"
#include "tracks/tracker.h"

namespace visa::app {
namespace {

// "car=4,pedestrian=1.5" into the gates it names.
Status ParseGates(const std::string& value, std::array<double, kNumObjectClasses>* gates) {
  for (const std::string& item : cli::SplitList(value)) {
    const size_t eq = item.find('=');
    if (eq == std::string::npos) {
      return Status::InvalidArgument("'" + item + "' is not CLASS=METRES (e.g. car=4)");
    }
    const std::string name = item.substr(0, eq);
    std::optional<ObjectClass> c = ObjectClassFromName(name);
    if (!c) return Status::InvalidArgument(UnknownClassMessage(name));
    char* end = nullptr;
    const std::string number = item.substr(eq + 1);
    const double m = std::strtod(number.c_str(), &end);
    if (number.empty() || *end != '\0' || !(m > 0 && m < 1000)) {
      return Status::InvalidArgument("the gate of " + name +
                                     " must be a number of metres in (0, 1000)");
    }
    (*gates)[Index(*c)] = m;
  }
  return Status::Ok();
}

// The tracker's options from the flags, each checked.
StatusOr<tracks::TrackerOptions> CheckedTrackerOptions(double min_score, int64_t max_age,
                                                       const std::string& gates) {
  tracks::TrackerOptions options;
  if (Status s = ParseGates(gates, &options.gate_m); !s.ok()) return s.WithContext("--gates");
  if (!(min_score >= 0 && min_score <= 1))
    return Status::InvalidArgument("--min-score must be in [0, 1]");
  if (max_age < 1 || max_age > 1000) return Status::InvalidArgument("--max-age must be in 1..1000");
  options.min_score = min_score;
  options.max_age = static_cast<int>(max_age);
  return options;
}

// The tables to read: the scenes of --split or of the --scenes file, or every scene.
StatusOr<nuscenes::LoadOptions> SceneSelection(const std::string& dataroot,
                                               const std::string& version, const std::string& split,
                                               const std::string& scenes_file) {
  if (!split.empty() && !scenes_file.empty())
    return Status::InvalidArgument("give --split or --scenes, not both");
  nuscenes::LoadOptions lo(dataroot, version);
  if (split.empty() && scenes_file.empty()) return lo;
  StatusOr<std::vector<std::string>> scenes = scenes_file.empty()
                                                  ? nuscenes::SplitScenes(split, version)
                                                  : nuscenes::ReadSceneList(scenes_file);
  if (!scenes.ok())
    return scenes.status().WithContext(scenes_file.empty() ? "--split" : "--scenes");
  lo.scene_names = *scenes;
  lo.skip_missing_scenes = scenes_file.empty();
  return lo;
}

void PrintTrackSummary(const tracks::TrackStats& stats, const std::string& detections,
                       const std::string& out, double min_score) {
  if (stats.missing_samples > 0) {
    cli::Warn("visa track", std::to_string(stats.missing_samples) + " of the " +
                                std::to_string(stats.samples) +
                                " samples of the tracked scenes have no entry in " + detections +
                                "; tracked as frames without detections");
  }
  if (stats.tracked_boxes == 0) {
    std::ostringstream m;
    m << "no box was tracked (every detection under --min-score " << min_score << "?)";
    cli::Warn("visa track", m.str());
  }
  std::cout << "track: " << stats.detections << " detections in " << stats.scenes << " scenes -> "
            << stats.tracks << " tracks, " << stats.tracked_boxes << " tracked boxes in "
            << stats.samples << " samples; " << out << "\n";
}

}  // namespace

int RunTrack(const cli::Args& args) {
  std::string dataroot, version = "v1.0-trainval", split, scenes_file, detections, out, gates;
  double min_score = tracks::TrackerOptions().min_score;
  int64_t max_age = tracks::TrackerOptions().max_age;
  cli::FlagSet flags(
      "visa track",
      "Turns a detector's nuScenes detection submission (results.json) into a tracking "
      "submission with CenterPoint's greedy tracker: per scene and frame, each detection is "
      "moved back by its velocity and takes the nearest live track of its class within the "
      "class's gate, highest score first. All ten detection classes are tracked; barrier, "
      "traffic_cone and construction_vehicle, outside the tracking benchmark's seven, are "
      "written under visa_extra_results, which the devkit does not read (docs/tracks.md).",
      "visa track --dataroot /data/nuscenes --version v1.0-trainval --split val "
      "--detections results.json --out tracks.json");
  flags.String("dataroot", &dataroot, "nuScenes dataroot (holds <version>/)", true);
  flags.String("version", &version, "table version: v1.0-trainval, v1.0-mini, ...");
  flags.String("split", &split,
               "train, val, test, mini_train or mini_val (devkit lists); default: all scenes");
  flags.String("scenes", &scenes_file, "file of scene names, one per line (instead of --split)");
  flags.String("detections", &detections, "the detection submission (results.json)", true);
  flags.String("out", &out, "the tracking submission to write (JSON)", true);
  flags.Double("min-score", &min_score,
               "a detection under this score continues a track but never starts one (0: "
               "every detection may, as CenterPoint's nuScenes tracker)");
  flags.Int("max-age", &max_age,
            "frames a track lives on without a detection, plus one (CenterPoint's --max_age)");
  flags.String("gates", &gates,
               "per-class association gates in metres, CLASS=M,... over the defaults (car=4, "
               "truck=4, bus=5.5, trailer=3, pedestrian=1, motorcycle=13, bicycle=3, "
               "construction_vehicle=4, barrier=1, traffic_cone=1)");
  if (int rc = flags.ParseOrExit(args); rc >= 0) return rc;
  StatusOr<tracks::TrackerOptions> options = CheckedTrackerOptions(min_score, max_age, gates);
  if (!options.ok()) return cli::Fail("visa track", options.status(), cli::kExitUsage);
  if (!std::filesystem::is_directory(dataroot))
    return cli::Fail("visa track", "--dataroot: no directory " + dataroot, cli::kExitUsage);
  StatusOr<nuscenes::LoadOptions> lo = SceneSelection(dataroot, version, split, scenes_file);
  if (!lo.ok()) return cli::Fail("visa track", lo.status(), cli::kExitUsage);
  std::cerr << "track: reading " << version << " tables\n";
  auto ds = nuscenes::LoadDataset(*lo);
  if (!ds.ok()) return cli::Fail("visa track", ds.status());
  std::cerr << "track: " << (*ds)->scenes().size() << " scenes, " << (*ds)->samples().size()
            << " samples; reading " << detections << "\n";
  cli::Progress reading("read (MiB)", 0);
  StatusOr<tracks::Submission> det =
      tracks::ReadSubmission(detections, tracks::SubmissionKind::kDetection, **ds, &reading);
  reading.Finish();
  if (!det.ok()) return cli::Fail("visa track", "--detections: " + det.status().message());

  tracks::TrackStats stats;
  cli::Progress progress("track", 0);
  StatusOr<tracks::Submission> tracked =
      tracks::TrackDetections(*det, **ds, *options, &progress, &stats);
  progress.Finish();
  if (!tracked.ok()) return cli::Fail("visa track", tracked.status());
  if (Status s = tracks::WriteSubmission(*tracked, **ds, out); !s.ok())
    return cli::Fail("visa track", s);
  PrintTrackSummary(stats, detections, out, min_score);
  return stats.tracked_boxes == 0 ? 1 : 0;
}

}  // namespace visa::app

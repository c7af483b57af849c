#include "app/extract_command.h"

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <nlohmann/json.hpp>

#include "app/path_kinds.h"
#include "cli/errors.h"
#include "cli/flags.h"
#include "cli/interrupt.h"
#include "cli/progress_bar.h"
#include "core/view_key.h"
#include "extract/crop_extractor.h"
#include "nuscenes/reader.h"
#include "nuscenes/splits.h"
#include "tracks/tracked_dataset.h"

namespace visa::app {
namespace {

namespace fs = std::filesystem;

// The flag of each stored setting, for messages that name the one that differs.
std::string FlagOfSetting(const std::string& key) {
  if (key == "scenes") return "--split/--scenes";
  std::string flag = "--" + key;
  std::replace(flag.begin(), flag.end(), '_', '-');
  return flag;
}

// The settings a resumed run must share with the first one. "views" may grow: a rerun with a
// larger --views adds the further views of every track (the first ones are the same crops);
// a smaller one is refused (it cannot take back crops already in the manifest). Settings of a
// directory whose manifest holds no crop (a run that failed before its first crop) bind
// nothing. *write says whether this run's settings are to be stored (WriteSettings), once the
// manifest holds a crop.
Status CheckSettings(const std::string& out, const nlohmann::json& settings, bool* write) {
  const std::string path = out + "/extract.json";
  const auto views_of = [](const nlohmann::json& j) {
    return j.contains("views") && j["views"].is_number_integer() ? j["views"].get<int64_t>() : 1;
  };
  *write = true;
  std::error_code ec;
  const std::string manifest = out + "/manifest.jsonl";
  std::ifstream in(path);
  if (!in || !fs::is_regular_file(manifest, ec) || fs::file_size(manifest, ec) == 0) {
    return Status::Ok();
  }
  nlohmann::json old = nlohmann::json::parse(in, nullptr, /*allow_exceptions=*/false);
  if (old.is_discarded() || !old.is_object()) return Status::DataLoss(path + " is not JSON");
  nlohmann::json old_rest = old, rest = settings;
  old_rest.erase("views");
  rest.erase("views");
  std::string differ;
  for (const nlohmann::json* side : {&old_rest, &rest}) {
    for (auto it = side->begin(); it != side->end(); ++it) {
      const std::string& k = it.key();
      if (side == &rest && old_rest.contains(k)) continue;  // named in the first pass
      if (old_rest.value(k, nlohmann::json()) == rest.value(k, nlohmann::json())) continue;
      differ += (differ.empty() ? "" : "; ") + FlagOfSetting(k) + " " +
                (old_rest.contains(k) ? old_rest[k].dump() : "unset") + " there, " +
                (rest.contains(k) ? rest[k].dump() : "unset") + " here";
    }
  }
  if (!differ.empty()) {
    return Status::FailedPrecondition(out + " holds crops made with other settings (" + differ +
                                      "); rerun with its settings to resume, or use a new --out");
  }
  const int64_t had = views_of(old), want = views_of(settings);
  if (want < had) {
    return Status::FailedPrecondition(out + " holds up to " + std::to_string(had) +
                                      " views per track; --views " + std::to_string(want) +
                                      " cannot remove them: rerun with --views " +
                                      std::to_string(had) + " or more, or use a new --out");
  }
  *write = want > had;
  return Status::Ok();
}

// Stores the settings once the manifest holds a crop (the first run's, or a larger --views).
Status WriteSettings(const std::string& out, const nlohmann::json& settings) {
  std::error_code ec;
  const std::string manifest = out + "/manifest.jsonl";
  if (!fs::is_regular_file(manifest, ec) || fs::file_size(manifest, ec) == 0) return Status::Ok();
  const std::string path = out + "/extract.json";
  const std::string tmp = path + ".tmp";
  {
    std::ofstream o(tmp);
    o << settings.dump(2) << "\n";
    if (!o.flush()) return Status::Internal("cannot write " + tmp);
  }
  fs::rename(tmp, path, ec);
  if (ec) return Status::Internal("cannot write " + path + ": " + ec.message());
  return Status::Ok();
}

// Objects in a plan: its crops of view rank 0.
int64_t Objects(const std::vector<nuscenes::PlannedCrop>& plan) {
  return std::count_if(plan.begin(), plan.end(),
                       [](const nuscenes::PlannedCrop& p) { return p.record.view_rank == 0; });
}

constexpr char kExtractCmd[] = "visa extract";

// The flags of visa extract.
struct ExtractFlags {
  std::string dataroot, version = "v1.0-trainval", split = "train", scenes_file, out,
                        select = "best", priority = "none", tracks_file;
  int64_t threads = 2, quality = 90, seed = 0, max_crop_pixels = 0, views = 1;
  double occlusion = 0.3;
};

// Checks the flags and sets the view selection of `so` from them; what is wrong with one ("" when
// nothing).
std::string CheckExtractFlags(const ExtractFlags& f, nuscenes::SelectOptions* so) {
  StatusOr<nuscenes::SelectMode> mode = nuscenes::SelectModeFromName(f.select);
  if (!mode.ok()) return "--select: " + mode.status().message();
  StatusOr<nuscenes::PriorityRule> rule = nuscenes::PriorityRuleFromName(f.priority);
  if (!rule.ok()) return "--priority: " + rule.status().message();
  if (f.views < 1 || f.views > kMaxViews)
    return "--views must be in 1.." + std::to_string(kMaxViews);
  if (f.threads < 1 || f.threads > 256) return "--threads must be in 1..256";
  if (f.quality < 1 || f.quality > 100) return "--jpeg-quality must be in 1..100";
  if (f.max_crop_pixels < 0) return "--max-crop-pixels must be >= 0 (0 = off)";
  if (!(f.occlusion >= 0 && f.occlusion <= 1)) return "--occlusion-threshold must be in [0, 1]";
  if (!fs::is_directory(f.dataroot)) return "--dataroot: no directory " + f.dataroot;
  if (std::string why = WrongKindOfPath("--out", f.out, PathUse::kCropsToWrite); !why.empty()) {
    return why;
  }
  so->mode = *mode;
  so->seed = static_cast<uint64_t>(f.seed);
  so->view.occlusion_threshold = f.occlusion;
  so->views = static_cast<int>(f.views);
  so->priority = *rule;
  return "";
}

// The settings a resumed run must share (CheckSettings).
nlohmann::json SettingsOf(const ExtractFlags& f, const nuscenes::SelectOptions& so) {
  nlohmann::json settings = {{"version", f.version},
                             {"scenes", f.scenes_file.empty() ? f.split : "file:" + f.scenes_file},
                             {"select", f.select},
                             {"seed", f.seed},
                             {"occlusion_threshold", f.occlusion}};
  // Only when set, so that a directory extracted before the option existed still resumes.
  if (f.max_crop_pixels > 0) settings["max_crop_pixels"] = f.max_crop_pixels;
  if (f.views > 1) settings["views"] = f.views;
  if (so.priority != nuscenes::PriorityRule::kNone) settings["priority"] = f.priority;
  if (!f.tracks_file.empty()) settings["tracks"] = f.tracks_file;
  return settings;
}

// The boxes the crops are cut from: the annotations of the tables, or the tracks of --tracks in
// their place.
struct ExtractSource {
  std::unique_ptr<nuscenes::Dataset> tables;
  std::unique_ptr<nuscenes::Dataset> tracked;  // null without --tracks
  const nuscenes::Dataset& dataset() const { return tracked ? *tracked : *tables; }
};

// Reads the tables of `scenes` (and the tracks of --tracks), saying on stderr what it read.
StatusOr<ExtractSource> LoadExtractSource(const ExtractFlags& f,
                                          const std::vector<std::string>& scenes) {
  std::cerr << "extract: reading " << f.version << " tables (" << scenes.size() << " scenes)\n";
  nuscenes::LoadOptions lo(f.dataroot, f.version);
  lo.scene_names = scenes;
  lo.skip_missing_scenes = f.scenes_file.empty();  // a split over a partial dataset: what is there
  auto ds = nuscenes::LoadDataset(lo);
  if (!ds.ok()) return f.scenes_file.empty() ? ds.status() : ds.status().WithContext("--scenes");
  ExtractSource source;
  source.tables = std::move(*ds);
  const size_t found = source.tables->scenes().size();
  if (found < scenes.size()) {
    cli::Warn(kExtractCmd, std::to_string(scenes.size() - found) + " of the " +
                               std::to_string(scenes.size()) + " scenes of split " + f.split +
                               " are not in the tables");
  }
  if (found == 0) return Status::NotFound("no scene of split " + f.split + " is in the tables");
  if (!f.tracks_file.empty()) {
    auto t = tracks::ReadTrackedDataset(f.tracks_file, *source.tables);
    if (!t.ok()) return t.status().WithContext("--tracks");
    source.tracked = std::move(*t);
  }
  const nuscenes::Dataset& d = source.dataset();
  std::cerr << "extract: " << d.samples().size() << " samples, " << d.annotations().size()
            << (source.tracked ? " tracked" : "") << " boxes; selecting views\n";
  return source;
}

// How the crops are written (an interrupt stops the run through the bar given to ExtractCrops).
extract::ExtractOptions ExtractOptionsOf(const ExtractFlags& f) {
  extract::ExtractOptions eo;
  eo.out = f.out;
  eo.threads = static_cast<int>(f.threads);
  eo.jpeg_quality = static_cast<int>(f.quality);
  eo.max_crop_pixels = f.max_crop_pixels;
  return eo;
}

// The summary line on stdout.
void PrintExtractSummary(const extract::ExtractStats& st, int64_t views,
                         const std::vector<nuscenes::PlannedCrop>& plan, const std::string& out) {
  std::cout << "extract: " << st.written << " crops written, " << st.skipped << " already there, "
            << st.planned << (views > 1 ? " crops of " + std::to_string(Objects(plan)) : "")
            << " objects";
  if (st.skipped_views > 0) {
    std::cout << "; " << st.skipped_views << " views skipped (" << st.skipped_view_crops
              << " crops; their source image is missing or bad, see the warnings; rerun once "
                 "fixed)";
  }
  std::cout << "; manifest " << out << "/manifest.jsonl\n";
}

}  // namespace

int RunExtract(const cli::Args& args) {
  ExtractFlags f;
  cli::FlagSet flags(
      kExtractCmd,
      "Projects every annotated box of a nuScenes f.split into the six cameras, picks one crop per "
      "object over its track (paper, Appendix: best view, 10% / 8 px padding, 24 px minimum), "
      "and writes the crops as JPEG files with a manifest (JSONL of crop records). With --views "
      "K, each track also gets its next-best f.views (for re-audits), ranked the same way, each "
      "from another sample or camera. Resumable: crops already written are skipped; a rerun "
      "with a larger --views adds the further f.views.",
      "visa extract --dataroot /data/nuscenes --version v1.0-trainval --split train --out crops/");
  flags.String("dataroot", &f.dataroot, "nuScenes f.dataroot (holds <f.version>/ and samples/)",
               true);
  flags.String("version", &f.version, "table f.version: v1.0-trainval, v1.0-mini, ...");
  flags.String("split", &f.split, "train, val, test, mini_train or mini_val (devkit lists)");
  flags.String("scenes", &f.scenes_file, "file of scene names, one per line (instead of --split)");
  flags.String("out", &f.out, "output directory (crops/ and manifest.jsonl)", true);
  flags.String("tracks", &f.tracks_file,
               "a tracking submission (visa track's output, or any tracker's results.json) whose "
               "tracks take the place of the annotations: one crop per track by the same view "
               "rule, keyed track-<scene token>-<tracking id>, the class the tracker's "
               "(docs/tracks.md)");
  flags.String("select", &f.select, "view selection: best (the paper), random or largest");
  flags.Int("seed", &f.seed, "seed of --select random");
  flags.Int("views", &f.views,
            "views per track, 1..8: the best (the paper) and up to K-1 next-best ones, each with "
            "its view_rank and instance_key in the manifest (a box without an instance token "
            "has one)");
  flags.String("priority", &f.priority,
               "queue f.priority in the manifest: none, or rare-first (bicycle, bus, "
               "construction_vehicle, motorcycle, traffic_cone and trailer get f.priority 1, so "
               "an interrupted or budgeted audit has covered them first)");
  flags.Double("occlusion-threshold", &f.occlusion, "occluded below this visible ratio");
  flags.Int("threads", &f.threads, "worker f.threads (each decodes whole images)");
  flags.Int("jpeg-quality", &f.quality, "JPEG f.quality of the crops (1..100)");
  flags.Int("max-crop-pixels", &f.max_crop_pixels,
            "resize a crop with more pixels than this, keeping its aspect ratio (0 = off, as in "
            "the paper)");
  if (int rc = flags.ParseOrExit(args); rc >= 0) return rc;
  nuscenes::SelectOptions so;
  if (std::string why = CheckExtractFlags(f, &so); !why.empty()) {
    return cli::Fail(kExtractCmd, why, cli::kExitUsage);
  }
  StatusOr<std::vector<std::string>> scenes = f.scenes_file.empty()
                                                  ? nuscenes::SplitScenes(f.split, f.version)
                                                  : nuscenes::ReadSceneList(f.scenes_file);
  if (!scenes.ok()) {
    return cli::Fail(
        kExtractCmd,
        (f.scenes_file.empty() ? "--split: " : "--scenes: ") + scenes.status().message(),
        cli::kExitUsage);
  }
  const nlohmann::json settings = SettingsOf(f, so);
  bool write_settings = false;
  if (Status s = CheckSettings(f.out, settings, &write_settings); !s.ok())
    return cli::Fail(kExtractCmd, s);

  cli::InstallInterruptHandlers();
  StatusOr<ExtractSource> source = LoadExtractSource(f, *scenes);
  if (!source.ok()) return cli::Fail(kExtractCmd, source.status());
  std::vector<nuscenes::PlannedCrop> plan = nuscenes::PlanCrops(source->dataset(), so);

  const extract::ExtractOptions eo = ExtractOptionsOf(f);
  cli::Progress progress("extract", static_cast<int64_t>(plan.size()));
  StatusOr<extract::ExtractStats> st =
      extract::ExtractCrops(source->dataset(), plan, eo, &progress);
  progress.Finish();
  // Also after a failure: crops written before it bind a rerun to these settings.
  if (write_settings) {
    if (Status s = WriteSettings(f.out, settings); !s.ok()) return cli::Fail(kExtractCmd, s);
  }
  if (!st.ok()) return cli::Fail(kExtractCmd, st.status().message() + " (rerun to resume)");
  for (const std::string& w : st->warnings) cli::Warn(kExtractCmd, w);
  PrintExtractSummary(*st, f.views, plan, f.out);
  if (st->interrupted) return cli::Interrupted(kExtractCmd);
  return 0;
}

}  // namespace visa::app

#include "app/train_demo.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>

#include "cli/errors.h"
#include "core/record_json.h"
#include "core/shard.h"
#include "fetch/audit_fetcher.h"
#include "nuscenes/reader.h"
#include "tracks/tracked_dataset.h"
#include "trainer/demo_head.h"
#include "trainer/det_random.h"
#include "trainer/nuscenes_frames.h"
#include "trainer/occupancy_labels.h"
#include "trainer/priors.h"
#include "trainer/visa_frame.h"

namespace visa::app {
namespace {

namespace fs = std::filesystem;
constexpr int kC = kNumOccupancyValues;

struct DemoFrame {
  trainer::Frame frame;
  std::string labels_path;
  int scene = 0;
};

// One synthetic teacher audit per instance of the dataset (see train_demo.h).
Status WriteTeacherAudits(const nuscenes::Dataset& ds, const DemoOptions& o,
                          const std::string& path, int* count) {
  std::ofstream out(path, std::ios::trunc);
  if (!out) return Status::Unavailable(path + ": cannot create");
  const trainer::VisaOptions defaults;
  for (const nuscenes::Instance& inst : ds.instances()) {
    const std::optional<ObjectClass>& gt = ds.categories()[inst.category].object_class;
    if (!gt || inst.annotations.empty()) continue;
    trainer::DetRandom rng(trainer::MixSeed(o.seed, Fnv1a64(inst.token.Hex())));
    const auto& neighbours = trainer::HandCraftedNeighbours(*gt);
    const bool right = rng.Uniform() < o.teacher_accuracy;
    ObjectClass said = right ? *gt : neighbours[rng.Below(neighbours.size())];
    AuditRecord r;
    const nuscenes::Annotation& first = ds.annotation(inst.annotations.front());
    const nuscenes::Sample& s = ds.sample(first.sample);
    r.crop.audit_key = inst.token.Hex();
    r.crop.instance_token = inst.token.Hex();
    r.crop.scene_token = ds.scene(s.scene).token.Hex();
    r.crop.sample_token = s.token.Hex();
    r.crop.frame_index = s.frame_index;
    r.crop.box_index = first.box_index;
    r.crop.annotation_class = *gt;
    r.status = AuditStatus::kValid;
    r.model = "synthetic-teacher";
    r.audit.cls = said;
    r.audit.confidence = right ? 0.6 + 0.4 * rng.Uniform() : 0.2 + 0.4 * rng.Uniform();
    r.audit.reliability = right ? 0.5 + 0.5 * rng.Uniform() : 0.1 + 0.5 * rng.Uniform();
    std::vector<Confusion> conf;
    for (ObjectClass c : said == *gt ? neighbours : std::vector<ObjectClass>{*gt}) {
      if (c != said && conf.size() < 3) conf.push_back({c, 0.3 * rng.Uniform()});
    }
    r.audit.confusions = conf;
    r.audit.attributes = defaults.matrix.Row(said);
    r.audit.visibility = right ? Visibility::kClear : Visibility::kPartial;
    r.audit.reason = "synthetic teacher";
    out << AuditRecordToJsonLine(r) << "\n";
    ++*count;
  }
  if (!out) return Status::Unavailable(path + ": write failed");
  return Status::Ok();
}

// What the two runs share: the frames with labels, their split, the audits.
struct DemoData {
  DemoData(const DemoOptions& options, const trainer::GridSpec& g) : o(options), grid(g) {}
  const DemoOptions& o;
  const trainer::GridSpec& grid;
  std::vector<DemoFrame> frames;
  std::vector<const DemoFrame*> train, val;
  std::vector<trainer::Occ3dLabels> labels;  // of every frame, read once
  std::unique_ptr<fetch::AuditFetcher> fetcher;
  std::vector<float> dense_logits;  // the VISA run's logits, grid.VoxelCount() x kC
  size_t IndexOf(const DemoFrame* f) const { return static_cast<size_t>(f - frames.data()); }
};

// Every sample with an Occ3D labels.npz under `gts`, by scene.
Status CollectDemoFrames(const nuscenes::Dataset& ds, const std::string& gts, DemoData* data) {
  for (size_t sc = 0; sc < ds.scenes().size(); ++sc) {
    const nuscenes::Scene& scene = ds.scene(static_cast<int>(sc));
    for (int s : scene.samples) {
      std::string path = gts + "/" + scene.name + "/" + ds.sample(s).token.Hex() + "/labels.npz";
      if (!fs::exists(path)) continue;
      StatusOr<trainer::Frame> f = trainer::FrameFromSample(ds, s, data->grid.frame);
      if (!f.ok()) return f.status();
      data->frames.push_back({std::move(f).value(), path, static_cast<int>(sc)});
    }
  }
  if (data->frames.size() < 2) {
    return Status::InvalidArgument(gts + ": fewer than 2 samples have Occ3D labels.npz");
  }
  return Status::Ok();
}

// Holds out the last scenes (or the last samples when there is one scene).
Status SplitDemoFrames(int scenes, double val_fraction, DemoData* data) {
  const std::vector<DemoFrame>& frames = data->frames;
  if (scenes >= 2) {
    int n_val = std::max(1, static_cast<int>(std::lround(val_fraction * scenes)));
    for (const DemoFrame& f : frames) {
      (f.scene >= scenes - n_val ? data->val : data->train).push_back(&f);
    }
  } else {
    size_t n_val = std::max<size_t>(1, static_cast<size_t>(val_fraction * frames.size()));
    for (size_t i = 0; i < frames.size(); ++i) {
      (i + n_val >= frames.size() ? data->val : data->train).push_back(&frames[i]);
    }
  }
  if (data->train.empty()) {
    return Status::InvalidArgument("no training frames left after the split");
  }
  return Status::Ok();
}

// The audits: the export given, or the synthetic teacher's written first; behind a fetcher.
Status OpenDemoAudits(const nuscenes::Dataset& ds, DemoData* data, DemoReport* report,
                      std::ostream& log) {
  const DemoOptions& o = data->o;
  std::string audits = o.audits_jsonl;
  if (audits.empty()) {
    std::string dir = o.work_dir.empty() ? o.dataroot : o.work_dir;
    audits = dir + "/teacher_audits.jsonl";
    VISA_RETURN_IF_ERROR(WriteTeacherAudits(ds, o, audits, &report->audits));
  }
  StatusOr<std::unique_ptr<fetch::JsonlAuditSource>> src = fetch::JsonlAuditSource::Open(audits);
  if (!src.ok()) return src.status();
  if (!o.audits_jsonl.empty()) report->audits = static_cast<int>((*src)->size());
  data->fetcher = std::make_unique<fetch::AuditFetcher>(std::move(src).value());
  log << "demo: " << data->train.size() << " training and " << data->val.size()
      << " validation frames, " << report->audits << " audits ("
      << (o.audits_jsonl.empty() ? "synthetic teacher" : audits) << ")\n"
      << "demo: the head's input is simulated (label embedding + noise, no camera backbone)\n";
  return Status::Ok();
}

std::vector<std::string> DemoAuditKeys(const DemoFrame& f) {
  std::vector<std::string> keys;
  for (const trainer::FrameBox& b : f.frame.boxes) keys.push_back(AuditKeyOf(f.frame, b));
  return keys;
}

// The VISA losses of one step over the head's logits, their gradient added into step->grad.
StatusOr<double> AddVisaGradient(DemoData* data, const DemoFrame& f, int epoch,
                                 const trainer::DemoHead& head, trainer::DemoStep* step,
                                 trainer::BoxUsage* usage) {
  const trainer::GridSpec& grid = data->grid;
  for (size_t i = 0; i < step->voxels.size(); ++i) {
    for (int c = 0; c < kC; ++c) {
      data->dense_logits[step->voxels[i] * kC + c] = static_cast<float>(step->logits[i * kC + c]);
    }
  }
  StatusOr<fetch::FrameAudits> a = data->fetcher->Fetch(DemoAuditKeys(f));
  if (!a.ok()) return a.status();
  trainer::VisaOptions vo = data->o.visa;
  vo.seed = trainer::MixSeed(data->o.visa.seed, epoch);
  StatusOr<trainer::FrameResult> r = trainer::ComputeVisaFrame(
      f.frame, grid, data->labels[data->IndexOf(&f)].semantics,
      trainer::LogitsView::ChannelsLast(data->dense_logits.data(), grid.VoxelCount(), kC),
      a->Lookup(), vo);
  if (!r.ok()) return r.status();
  usage->Merge(r->usage);
  for (size_t k = 0; k < r->grad.voxels.size(); ++k) {
    int32_t i = head.RowOf(r->grad.voxels[k]);
    if (i < 0) continue;  // not in the sampled set (only with label_filter none)
    for (int c = 0; c < kC; ++c) step->grad[i * kC + c] += r->grad.Row(k)[c];
  }
  return r->losses.total;
}

// One epoch over the training frames; its mean losses appended to `run`.
Status TrainDemoEpoch(DemoData* data, bool with_visa, int epoch, trainer::DemoHead* head,
                      trainer::BoxUsage* usage, DemoRun* run) {
  const std::vector<const DemoFrame*>& train = data->train;
  double occ_sum = 0, visa_sum = 0;
  for (size_t step = 0; step < train.size(); ++step) {
    const size_t fi = data->IndexOf(train[step]);
    if (step + 1 < train.size()) data->fetcher->Prefetch(DemoAuditKeys(*train[step + 1]));
    trainer::DemoStep st =
        head->Forward(fi, data->labels[fi].semantics, data->o.free_voxels_per_frame, epoch);
    occ_sum += st.occ_loss;
    if (with_visa) {
      StatusOr<double> v = AddVisaGradient(data, *train[step], epoch, *head, &st, usage);
      if (!v.ok()) return v.status();
      visa_sum += *v;
    }
    head->Apply(st, data->o.learning_rate);
  }
  run->occ_loss.push_back(occ_sum / train.size());
  run->visa_loss.push_back(visa_sum / train.size());
  return Status::Ok();
}

// Trains a fresh head, then evaluates it on the held-out frames as OccWorld's code does on
// these Occ3D-grid labels: every voxel, classes 0..16.
Status TrainDemoRun(DemoData* data, bool with_visa, DemoRun* run, std::ostream& log) {
  const DemoOptions& o = data->o;
  trainer::DemoHead head(data->grid.VoxelCount(), {o.feature_dim, o.feature_noise, o.seed});
  // One "call" per epoch: its boxes no loss used, or mostly outside the grid, are said.
  trainer::UsageMonitor monitor(data->grid, /*every_calls=*/1);
  for (int epoch = 0; epoch < o.epochs; ++epoch) {
    trainer::BoxUsage usage;
    VISA_RETURN_IF_ERROR(TrainDemoEpoch(data, with_visa, epoch, &head, &usage, run));
    if (with_visa) {
      for (const std::string& w : monitor.Observe(usage)) {
        cli::Warn("visa_train_demo", "epoch " + std::to_string(epoch + 1) + ": " + w);
      }
    }
    log << "  " << run->name << " epoch " << epoch + 1 << ": L_occ " << run->occ_loss.back();
    if (with_visa) log << "   L_VISA " << run->visa_loss.back();
    log << "\n";
  }
  trainer::OccupancyEvaluator eval(trainer::Protocol::kOccWorld, data->grid);
  for (const DemoFrame* df : data->val.empty() ? data->train : data->val) {
    const size_t fi = data->IndexOf(df);
    const std::vector<uint8_t>& y = data->labels[fi].semantics;
    VISA_RETURN_IF_ERROR(eval.Add(y, head.Predict(fi, y)));
  }
  run->metrics = eval.Result();
  return Status::Ok();
}

}  // namespace

StatusOr<DemoReport> RunTrainDemo(const DemoOptions& o, std::ostream& log) {
  const auto t0 = std::chrono::steady_clock::now();
  StatusOr<std::unique_ptr<nuscenes::Dataset>> dsr = nuscenes::LoadDataset({o.dataroot, o.version});
  if (!dsr.ok()) return dsr.status();
  // Without annotations: the frames hold a tracker's boxes (tracks/tracked_dataset.h).
  if (!o.tracks.empty()) {
    dsr = tracks::ReadTrackedDataset(o.tracks, **dsr);
    if (!dsr.ok()) return dsr.status().WithContext("--tracks");
  }
  const nuscenes::Dataset& ds = **dsr;
  DemoData data(o, trainer::Occ3dGrid());
  VISA_RETURN_IF_ERROR(CollectDemoFrames(ds, o.gts.empty() ? o.dataroot + "/gts" : o.gts, &data));
  VISA_RETURN_IF_ERROR(
      SplitDemoFrames(static_cast<int>(ds.scenes().size()), o.val_fraction, &data));
  DemoReport report;
  report.train_frames = static_cast<int>(data.train.size());
  report.val_frames = static_cast<int>(data.val.size());
  VISA_RETURN_IF_ERROR(OpenDemoAudits(ds, &data, &report, log));
  data.labels.resize(data.frames.size());
  for (size_t i = 0; i < data.frames.size(); ++i) {
    StatusOr<trainer::Occ3dLabels> l = trainer::ReadOcc3dLabels(data.frames[i].labels_path);
    if (!l.ok()) return l.status();
    data.labels[i] = std::move(l).value();
  }
  data.dense_logits.assign(static_cast<size_t>(data.grid.VoxelCount()) * kC, 0.0f);

  report.baseline.name = "head";
  report.visa.name = "head + VISA";
  VISA_RETURN_IF_ERROR(TrainDemoRun(&data, false, &report.baseline, log));
  VISA_RETURN_IF_ERROR(TrainDemoRun(&data, true, &report.visa, log));
  log << "\n"
      << FormatMetricsTable(report.baseline.metrics, report.baseline.name) << "\n"
      << FormatMetricsTable(report.visa.metrics, report.visa.name);
  const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  log << "demo: done in " << secs << " s (one run each, one seed: differences between the two "
      << "rows are not a measured improvement)\n";
  return report;
}

}  // namespace visa::app

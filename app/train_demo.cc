#include "app/train_demo.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>

#include "core/record_json.h"
#include "core/shard.h"
#include "nuscenes/reader.h"
#include "tracks/tracked_dataset.h"
#include "trainer/audit_fetcher.h"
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

// Label embeddings: confusable classes share most of their direction.
std::vector<float> Embeddings(int d, uint64_t seed) {
  trainer::DetRandom rng(trainer::MixSeed(seed, 0xe11b));
  std::vector<float> own(kC * d), group(5 * d);
  for (float& x : own) x = static_cast<float>(rng.Normal());
  for (float& x : group) x = static_cast<float>(rng.Normal());
  auto group_of = [](int label) {
    switch (label) {
      case 3:
      case 5:
      case 9:
      case 10:
        return 0;  // bus, construction vehicle, trailer, truck
      case 2:
      case 6:
        return 1;  // bicycle, motorcycle
      case 1:
      case 8:
        return 2;  // barrier, traffic cone
      case 4:
        return 3;  // car
      default:
        return -1;
    }
  };
  std::vector<float> e(kC * d);
  for (int l = 0; l < kC; ++l) {
    int g = group_of(l);
    for (int k = 0; k < d; ++k) {
      e[l * d + k] = g < 0 ? own[l * d + k] : 0.45f * own[l * d + k] + 0.9f * group[g * d + k];
    }
  }
  return e;
}

// The feature of voxel v in frame t: embedding + uniform noise of standard deviation sigma.
void Feature(const std::vector<float>& emb, int label, int d, double sigma, uint64_t seed,
             float* out) {
  trainer::DetRandom rng(seed);
  const double a = sigma * std::sqrt(3.0);
  for (int k = 0; k < d; ++k) {
    out[k] = emb[label * d + k] + static_cast<float>(a * (2 * rng.Uniform() - 1));
  }
}

struct Head {
  int d;
  std::vector<double> w, b;  // kC x d, kC
  explicit Head(int dim) : d(dim), w(kC * dim, 0.0), b(kC, 0.0) {}
  void Logits(const float* f, double* z) const {
    for (int c = 0; c < kC; ++c) {
      double s = b[c];
      for (int k = 0; k < d; ++k) s += w[c * d + k] * f[k];
      z[c] = s;
    }
  }
};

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
  const std::string gts = o.gts.empty() ? o.dataroot + "/gts" : o.gts;
  const trainer::GridSpec& grid = trainer::Occ3dGrid();

  std::vector<DemoFrame> frames;
  for (size_t sc = 0; sc < ds.scenes().size(); ++sc) {
    const nuscenes::Scene& scene = ds.scene(static_cast<int>(sc));
    for (int s : scene.samples) {
      std::string path = gts + "/" + scene.name + "/" + ds.sample(s).token.Hex() + "/labels.npz";
      if (!fs::exists(path)) continue;
      StatusOr<trainer::Frame> f = trainer::FrameFromSample(ds, s, grid.frame);
      if (!f.ok()) return f.status();
      frames.push_back({std::move(f).value(), path, static_cast<int>(sc)});
    }
  }
  if (frames.size() < 2) {
    return Status::InvalidArgument(gts + ": fewer than 2 samples have Occ3D labels.npz");
  }
  // Hold out the last scenes (or the last samples when there is one scene).
  const int scenes = static_cast<int>(ds.scenes().size());
  std::vector<const DemoFrame*> train, val;
  if (scenes >= 2) {
    int n_val = std::max(1, static_cast<int>(std::lround(o.val_fraction * scenes)));
    for (const DemoFrame& f : frames) (f.scene >= scenes - n_val ? val : train).push_back(&f);
  } else {
    size_t n_val = std::max<size_t>(1, static_cast<size_t>(o.val_fraction * frames.size()));
    for (size_t i = 0; i < frames.size(); ++i) {
      (i + n_val >= frames.size() ? val : train).push_back(&frames[i]);
    }
  }
  if (train.empty()) return Status::InvalidArgument("no training frames left after the split");

  DemoReport report;
  report.train_frames = static_cast<int>(train.size());
  report.val_frames = static_cast<int>(val.size());
  std::string audits = o.audits_jsonl;
  if (audits.empty()) {
    std::string dir = o.work_dir.empty() ? o.dataroot : o.work_dir;
    audits = dir + "/teacher_audits.jsonl";
    VISA_RETURN_IF_ERROR(WriteTeacherAudits(ds, o, audits, &report.audits));
  }
  StatusOr<std::unique_ptr<trainer::JsonlAuditSource>> src =
      trainer::JsonlAuditSource::Open(audits);
  if (!src.ok()) return src.status();
  if (!o.audits_jsonl.empty()) report.audits = static_cast<int>((*src)->size());
  trainer::AuditFetcher fetcher(std::move(src).value());
  log << "demo: " << train.size() << " training and " << val.size() << " validation frames, "
      << report.audits << " audits (" << (o.audits_jsonl.empty() ? "synthetic teacher" : audits)
      << ")\n"
      << "demo: the head's input is simulated (label embedding + noise, no camera backbone)\n";

  // Labels of every frame, read once.
  std::vector<trainer::Occ3dLabels> labels(frames.size());
  for (size_t i = 0; i < frames.size(); ++i) {
    StatusOr<trainer::Occ3dLabels> l = trainer::ReadOcc3dLabels(frames[i].labels_path);
    if (!l.ok()) return l.status();
    labels[i] = std::move(l).value();
  }
  auto index_of = [&](const DemoFrame* f) { return static_cast<size_t>(f - frames.data()); };
  const int d = o.feature_dim;
  const std::vector<float> emb = Embeddings(d, o.seed);
  auto voxel_seed = [&](size_t frame, int64_t v) {
    return trainer::MixSeed(o.seed, frame * 1000003ULL + static_cast<uint64_t>(v));
  };

  std::vector<float> dense_logits(static_cast<size_t>(grid.VoxelCount()) * kC, 0.0f);
  std::vector<int32_t> slot(grid.VoxelCount(), -1);

  auto train_run = [&](bool with_visa, DemoRun* run) -> Status {
    Head head(d);
    // One "call" per epoch: its boxes no loss used, or mostly outside the grid, are said.
    trainer::UsageMonitor monitor(grid, /*every_calls=*/1);
    for (int epoch = 0; epoch < o.epochs; ++epoch) {
      double occ_sum = 0, visa_sum = 0;
      trainer::BoxUsage usage;
      for (size_t step = 0; step < train.size(); ++step) {
        const size_t fi = index_of(train[step]);
        const std::vector<uint8_t>& y = labels[fi].semantics;
        if (step + 1 < train.size()) {  // prefetch the next frame's audits
          std::vector<std::string> keys;
          for (const trainer::FrameBox& b : train[step + 1]->frame.boxes) {
            keys.push_back(AuditKeyOf(train[step + 1]->frame, b));
          }
          fetcher.Prefetch(std::move(keys));
        }
        // The voxels of the occupancy loss: every non-free voxel and a sample of free ones.
        std::vector<int64_t> vox;
        for (int64_t v = 0; v < grid.VoxelCount(); ++v) {
          if (y[v] != kOccupancyFree) vox.push_back(v);
        }
        trainer::DetRandom pick(trainer::MixSeed(o.seed, fi * 131 + epoch));
        for (int k = 0; k < o.free_voxels_per_frame; ++k) {
          int64_t v = static_cast<int64_t>(pick.Below(grid.VoxelCount()));
          if (y[v] == kOccupancyFree && slot[v] < 0) {
            slot[v] = 0;
            vox.push_back(v);
          }
        }
        const size_t n = vox.size();
        std::vector<float> feat(n * d);
        std::vector<double> z(n * kC), dz(n * kC);
        double occ = 0;
        for (size_t i = 0; i < n; ++i) {
          slot[vox[i]] = static_cast<int32_t>(i);
          Feature(emb, y[vox[i]], d, o.feature_noise, voxel_seed(fi, vox[i]), &feat[i * d]);
          head.Logits(&feat[i * d], &z[i * kC]);
          double m = *std::max_element(&z[i * kC], &z[i * kC] + kC), sum = 0;
          for (int c = 0; c < kC; ++c) sum += std::exp(z[i * kC + c] - m);
          occ += (m + std::log(sum)) - z[i * kC + y[vox[i]]];
          for (int c = 0; c < kC; ++c) {
            double p = std::exp(z[i * kC + c] - m) / sum;
            dz[i * kC + c] = (p - (c == y[vox[i]] ? 1.0 : 0.0)) / static_cast<double>(n);
          }
        }
        occ /= static_cast<double>(n);
        occ_sum += occ;
        if (with_visa) {
          for (size_t i = 0; i < n; ++i) {
            for (int c = 0; c < kC; ++c) {
              dense_logits[vox[i] * kC + c] = static_cast<float>(z[i * kC + c]);
            }
          }
          std::vector<std::string> keys;
          for (const trainer::FrameBox& b : train[step]->frame.boxes) {
            keys.push_back(AuditKeyOf(train[step]->frame, b));
          }
          StatusOr<trainer::FrameAudits> a = fetcher.Fetch(keys);
          if (!a.ok()) return a.status();
          trainer::VisaOptions vo = o.visa;
          vo.seed = trainer::MixSeed(o.visa.seed, epoch);
          StatusOr<trainer::FrameResult> r = trainer::ComputeVisaFrame(
              train[step]->frame, grid, y,
              trainer::LogitsView::ChannelsLast(dense_logits.data(), grid.VoxelCount(), kC),
              a->Lookup(), vo);
          if (!r.ok()) return r.status();
          visa_sum += r->losses.total;
          usage.Merge(r->usage);
          for (size_t k = 0; k < r->grad.voxels.size(); ++k) {
            int32_t i = slot[r->grad.voxels[k]];
            if (i < 0) continue;  // not in the sampled set (only with label_filter none)
            for (int c = 0; c < kC; ++c) dz[i * kC + c] += r->grad.Row(k)[c];
          }
        }
        // SGD on the linear head.
        for (size_t i = 0; i < n; ++i) {
          for (int c = 0; c < kC; ++c) {
            const double g = o.learning_rate * dz[i * kC + c];
            if (g == 0) continue;
            head.b[c] -= g;
            for (int k = 0; k < d; ++k) head.w[c * d + k] -= g * feat[i * d + k];
          }
        }
        for (int64_t v : vox) slot[v] = -1;
      }
      if (with_visa) {
        for (const std::string& w : monitor.Observe(usage)) {
          std::cerr << "visa_train_demo: warning: epoch " << epoch + 1 << ": " << w << "\n";
        }
      }
      run->occ_loss.push_back(occ_sum / train.size());
      run->visa_loss.push_back(visa_sum / train.size());
      log << "  " << run->name << " epoch " << epoch + 1 << ": L_occ " << run->occ_loss.back();
      if (with_visa) log << "   L_VISA " << run->visa_loss.back();
      log << "\n";
    }
    // Evaluate on the held-out frames as OccWorld's code does on these Occ3D-grid labels:
    // every voxel, classes 0..16.
    trainer::OccupancyEvaluator eval(trainer::Protocol::kOccWorld, grid);
    const std::vector<const DemoFrame*>& eval_frames = val.empty() ? train : val;
    std::vector<uint8_t> pred(grid.VoxelCount());
    std::vector<float> f(d);
    double zz[kC];
    for (const DemoFrame* df : eval_frames) {
      const size_t fi = index_of(df);
      const std::vector<uint8_t>& y = labels[fi].semantics;
      for (int64_t v = 0; v < grid.VoxelCount(); ++v) {
        Feature(emb, y[v], d, o.feature_noise, voxel_seed(fi, v), f.data());
        head.Logits(f.data(), zz);
        pred[v] = static_cast<uint8_t>(std::max_element(zz, zz + kC) - zz);
      }
      VISA_RETURN_IF_ERROR(eval.Add(y, pred));
    }
    run->metrics = eval.Result();
    return Status::Ok();
  };

  report.baseline.name = "head";
  report.visa.name = "head + VISA";
  VISA_RETURN_IF_ERROR(train_run(false, &report.baseline));
  VISA_RETURN_IF_ERROR(train_run(true, &report.visa));
  log << "\n"
      << FormatMetricsTable(report.baseline.metrics, report.baseline.name) << "\n"
      << FormatMetricsTable(report.visa.metrics, report.visa.name);
  const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  log << "demo: done in " << secs << " s (one run each, one seed: differences between the two "
      << "rows are not a measured improvement)\n";
  return report;
}

}  // namespace visa::app

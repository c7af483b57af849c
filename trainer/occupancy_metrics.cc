#include "trainer/occupancy_metrics.h"

#include <algorithm>
#include <cmath>
#include <cstdio>

namespace visa::trainer {

std::string_view ProtocolName(Protocol p) {
  switch (p) {
    case Protocol::kSurroundOcc:
      return "surroundocc";
    case Protocol::kOcc3d:
      return "occ3d";
    case Protocol::kOccWorld:
      return "occworld";
  }
  return "?";
}

std::optional<Protocol> ProtocolFromName(std::string_view name) {
  for (Protocol p : {Protocol::kSurroundOcc, Protocol::kOcc3d, Protocol::kOccWorld}) {
    if (name == ProtocolName(p)) return p;
  }
  return std::nullopt;
}

std::string_view EvalMaskName(EvalMask m) {
  return m == EvalMask::kNone ? "none" : m == EvalMask::kCamera ? "camera" : "lidar";
}

std::optional<EvalMask> EvalMaskFromName(std::string_view name) {
  for (EvalMask m : {EvalMask::kNone, EvalMask::kCamera, EvalMask::kLidar}) {
    if (name == EvalMaskName(m)) return m;
  }
  return std::nullopt;
}

std::string_view AbsentClassName(AbsentClass a) {
  return a == AbsentClass::kSkip ? "skip" : "full";
}

std::optional<AbsentClass> AbsentClassFromName(std::string_view name) {
  if (name == "skip") return AbsentClass::kSkip;
  if (name == "full") return AbsentClass::kFull;
  return std::nullopt;
}

std::vector<int> MiouClasses(Protocol p) {
  std::vector<int> c;
  for (int k = p == Protocol::kSurroundOcc ? 1 : 0; k <= 16; ++k) c.push_back(k);
  return c;
}

EvalSpec SpecFor(Protocol p) {
  EvalSpec s;
  s.protocol = p;
  s.miou_classes = MiouClasses(p);
  switch (p) {
    case Protocol::kSurroundOcc:
      s.ignore_gt_noise = true;
      s.absent = AbsentClass::kFull;
      break;
    case Protocol::kOcc3d:
      s.mask = EvalMask::kCamera;
      s.absent = AbsentClass::kSkip;
      break;
    case Protocol::kOccWorld:
      s.absent = AbsentClass::kFull;
      break;
  }
  return s;
}

namespace {

// "1-16" for a contiguous run, else the list with runs folded: "0,2-4,8".
std::string ClassListText(const std::vector<int>& classes) {
  std::string out;
  for (size_t i = 0; i < classes.size();) {
    size_t j = i;
    while (j + 1 < classes.size() && classes[j + 1] == classes[j] + 1) ++j;
    if (!out.empty()) out += ",";
    out += std::to_string(classes[i]);
    if (j > i) out += "-" + std::to_string(classes[j]);
    i = j + 1;
  }
  return out;
}

StatusOr<int> ParseClassValue(std::string_view t, std::string_view part) {
  int v = 0;
  if (t.empty() || t.size() > 2) {
    return Status::InvalidArgument("class list: '" + std::string(part) +
                                   "' is not a label or a range of labels 0..16");
  }
  for (char c : t) {
    if (c < '0' || c > '9') {
      return Status::InvalidArgument("class list: '" + std::string(part) +
                                     "' is not a label or a range of labels 0..16");
    }
    v = v * 10 + (c - '0');
  }
  if (v > 16) {
    return Status::InvalidArgument("class list: " + std::to_string(v) +
                                   " is not a semantic class (0..16; 17 is free)");
  }
  return v;
}

}  // namespace

std::string EvalSpec::Describe() const {
  std::string out = "classes " + ClassListText(miou_classes) + " (" +
                    std::to_string(miou_classes.size()) + "), mask " +
                    std::string(EvalMaskName(mask));
  out += ignore_gt_noise ? ", ground-truth noise (0) not scored" : ", every label scored";
  out += absent == AbsentClass::kFull ? ", a class absent from the ground truth counts 100"
                                      : ", a class absent from gt and prediction left out";
  return out;
}

StatusOr<std::vector<int>> ParseClassList(std::string_view text) {
  std::vector<int> out;
  size_t pos = 0;
  while (pos <= text.size()) {
    size_t comma = text.find(',', pos);
    std::string_view part =
        text.substr(pos, comma == std::string_view::npos ? std::string_view::npos : comma - pos);
    while (!part.empty() && part.front() == ' ') part.remove_prefix(1);
    while (!part.empty() && part.back() == ' ') part.remove_suffix(1);
    size_t dash = part.find('-');
    StatusOr<int> lo = ParseClassValue(part.substr(0, dash), part);
    if (!lo.ok()) return lo.status();
    int hi_value = *lo;
    if (dash != std::string_view::npos) {
      StatusOr<int> hi = ParseClassValue(part.substr(dash + 1), part);
      if (!hi.ok()) return hi.status();
      if (*hi < *lo) {
        return Status::InvalidArgument("class list: range '" + std::string(part) +
                                       "' ends before it starts");
      }
      hi_value = *hi;
    }
    for (int v = *lo; v <= hi_value; ++v) out.push_back(v);
    if (comma == std::string_view::npos) break;
    pos = comma + 1;
  }
  std::sort(out.begin(), out.end());
  out.erase(std::unique(out.begin(), out.end()), out.end());
  return out;
}

void ConfusionMatrix::Merge(const ConfusionMatrix& o) {
  for (int g = 0; g < kNumOccupancyValues; ++g)
    for (int p = 0; p < kNumOccupancyValues; ++p) counts[g][p] += o.counts[g][p];
}

int64_t ConfusionMatrix::Total() const {
  int64_t t = 0;
  for (const auto& row : counts)
    for (int64_t c : row) t += c;
  return t;
}

namespace {

double Mean(const MetricSet& s, const std::vector<int>& classes) {
  double sum = 0;
  int n = 0;
  for (int c : classes) {
    if (std::isnan(s.class_iou[c])) continue;
    sum += s.class_iou[c];
    ++n;
  }
  return n == 0 ? std::nan("") : sum / n;
}

}  // namespace

MetricSet MetricsFromConfusion(const ConfusionMatrix& m, const EvalSpec& spec) {
  MetricSet s;
  s.voxels = m.Total();
  for (int c = 0; c < kNumOccupancyValues; ++c) {
    int64_t tp = m.counts[c][c], fp = 0, fn = 0;
    for (int k = 0; k < kNumOccupancyValues; ++k) {
      if (k == c) continue;
      fp += m.counts[k][c];
      fn += m.counts[c][k];
    }
    const int64_t seen = tp + fn, den = tp + fp + fn;
    if (spec.absent == AbsentClass::kFull && seen == 0) {
      s.class_iou[c] = 100.0;  // OccWorld / GaussianFormer: total_seen == 0 -> IoU 1
    } else {
      s.class_iou[c] = den == 0 ? std::nan("") : 100.0 * tp / den;
    }
  }
  // Geometry: occupied = not free (17), in the prediction too (a predicted 0 is occupied).
  // Ground-truth rows left out by the spec (noise, masked voxels) were never added.
  int64_t tp = 0, fp = 0, fn = 0;
  for (int g = 0; g < kNumOccupancyValues; ++g) {
    for (int q = 0; q < kNumOccupancyValues; ++q) {
      bool go = g != kOccupancyFree, po = q != kOccupancyFree;
      if (go && po) tp += m.counts[g][q];
      if (!go && po) fp += m.counts[g][q];
      if (go && !po) fn += m.counts[g][q];
    }
  }
  s.iou = tp + fp + fn == 0 ? std::nan("") : 100.0 * tp / (tp + fp + fn);
  s.miou = Mean(s, spec.miou_classes);
  std::vector<int> objects, rare;
  for (int c = 0; c < kNumObjectClasses; ++c) {
    objects.push_back(OccupancyLabel(ObjectClassAt(c)));
    if (IsRare(ObjectClassAt(c))) rare.push_back(OccupancyLabel(ObjectClassAt(c)));
  }
  s.object_miou = Mean(s, objects);
  s.rare_miou = Mean(s, rare);
  return s;
}

OccupancyEvaluator::OccupancyEvaluator(EvalSpec spec, const GridSpec& grid, double near_radius_m)
    : spec_(std::move(spec)), grid_(grid), is_near_(grid.VoxelCount()) {
  for (int i = 0; i < grid.dims.x(); ++i)
    for (int j = 0; j < grid.dims.y(); ++j) {
      Eigen::Vector3d c = grid.VoxelCenter(i, j, 0);
      bool near = std::hypot(c.x(), c.y()) <= near_radius_m;
      for (int k = 0; k < grid.dims.z(); ++k) is_near_[grid.Flat(i, j, k)] = near;
    }
}

Status OccupancyEvaluator::Add(std::span<const uint8_t> gt, std::span<const uint8_t> pred,
                               std::span<const uint8_t> mask, std::span<const uint8_t> scored) {
  const size_t n = static_cast<size_t>(grid_.VoxelCount());
  if (gt.size() != n || pred.size() != n) {
    return Status::InvalidArgument("evaluator: ground truth has " + std::to_string(gt.size()) +
                                   " and prediction " + std::to_string(pred.size()) +
                                   " voxels, the grid " + std::to_string(n));
  }
  const bool masked = spec_.mask != EvalMask::kNone;
  if (masked && mask.size() != n) {
    return Status::InvalidArgument("evaluator: the " + std::string(EvalMaskName(spec_.mask)) +
                                   " mask is required (mask_" +
                                   std::string(EvalMaskName(spec_.mask)) + " of the labels)");
  }
  if (!scored.empty() && scored.size() != n) {
    return Status::InvalidArgument("evaluator: the scored-voxel mask has " +
                                   std::to_string(scored.size()) + " voxels, the grid " +
                                   std::to_string(n));
  }
  ConfusionMatrix all, near;
  for (size_t v = 0; v < n; ++v) {
    const int g = gt[v], p = pred[v];
    if (g >= kNumOccupancyValues || p >= kNumOccupancyValues) {
      return Status::InvalidArgument("evaluator: label " + std::to_string(std::max(g, p)) +
                                     " at voxel " + std::to_string(v) + " is not 0..17");
    }
    if (masked && mask[v] == 0) continue;
    if (spec_.ignore_gt_noise && g == 0) continue;
    if (!scored.empty() && scored[v] == 0) continue;
    all.Add(g, p);
    if (is_near_[v]) near.Add(g, p);
  }
  all_.Merge(all);
  near_.Merge(near);
  ++frames_;
  return Status::Ok();
}

void OccupancyEvaluator::Merge(const OccupancyEvaluator& other) {
  all_.Merge(other.all_);
  near_.Merge(other.near_);
  frames_ += other.frames_;
}

OccupancyMetrics OccupancyEvaluator::Result() const {
  OccupancyMetrics m;
  m.spec = spec_;
  m.frames = frames_;
  m.all = MetricsFromConfusion(all_, spec_);
  m.near = MetricsFromConfusion(near_, spec_);
  return m;
}

namespace {

std::string Cell(double v, int width) {
  char buf[32];
  if (std::isnan(v)) {
    std::snprintf(buf, sizeof buf, "%*s", width, "-");
  } else {
    std::snprintf(buf, sizeof buf, "%*.2f", width, v);
  }
  return buf;
}

}  // namespace

std::string FormatMetricsTable(const OccupancyMetrics& m, std::string_view method) {
  const std::vector<int>& classes = m.spec.miou_classes;
  const int w = 11;
  std::string out;
  char line[256];
  std::snprintf(line, sizeof line, "protocol %s: %lld frames, %lld voxels evaluated\n",
                std::string(ProtocolName(m.spec.protocol)).c_str(),
                static_cast<long long>(m.frames), static_cast<long long>(m.all.voxels));
  out += line;
  out += "  " + m.spec.Describe() + "\n";
  std::string header = "Method" + std::string(std::max<int>(0, 22 - 6), ' ');
  std::string row = std::string(method).substr(0, 21);
  row += std::string(22 - row.size(), ' ');
  auto col = [&](std::string_view name, double v) {
    std::string n(name.substr(0, w - 1));
    header += std::string(w - n.size(), ' ') + n;
    row += Cell(v, w);
  };
  col("IoU", m.all.iou);
  col("mIoU", m.all.miou);
  for (int c : classes) col(OccupancyShortName(c), m.all.class_iou[c]);
  out += header + "\n" + row + "\n";
  std::snprintf(line, sizeof line, "object mIoU %s   rare mIoU %s\n",
                Cell(m.all.object_miou, 0).c_str(), Cell(m.all.rare_miou, 0).c_str());
  out += line;
  std::snprintf(line, sizeof line,
                "near field (<= 20 m, %lld voxels): IoU %s   mIoU %s   object mIoU %s   rare "
                "mIoU %s\n",
                static_cast<long long>(m.near.voxels), Cell(m.near.iou, 0).c_str(),
                Cell(m.near.miou, 0).c_str(), Cell(m.near.object_miou, 0).c_str(),
                Cell(m.near.rare_miou, 0).c_str());
  out += line;
  return out;
}

}  // namespace visa::trainer

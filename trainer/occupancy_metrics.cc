#include "trainer/occupancy_metrics.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <iterator>

namespace visa::trainer {

namespace {

constexpr Protocol kAllProtocols[] = {Protocol::kOccWorld, Protocol::kOcc3d,
                                      Protocol::kGaussianFormer, Protocol::kGaussianWorld,
                                      Protocol::kSurroundOcc};

}  // namespace

std::string_view ProtocolName(Protocol p) {
  switch (p) {
    case Protocol::kGaussianFormer:
      return "gaussianformer";
    case Protocol::kOcc3d:
      return "occ3d";
    case Protocol::kOccWorld:
      return "occworld";
    case Protocol::kGaussianWorld:
      return "gaussianworld";
    case Protocol::kSurroundOcc:
      return "surroundocc";
  }
  return "?";
}

std::optional<Protocol> ProtocolFromName(std::string_view name) {
  for (Protocol p : kAllProtocols) {
    if (name == ProtocolName(p)) return p;
  }
  return std::nullopt;
}

std::string ProtocolNames() {
  std::string out;
  const size_t n = std::size(kAllProtocols);
  for (size_t i = 0; i < n; ++i) {
    if (i > 0) out += i + 1 == n ? " or " : ", ";
    out += ProtocolName(kAllProtocols[i]);
  }
  return out;
}

bool ReadsOcc3dLabels(Protocol p) { return p == Protocol::kOccWorld || p == Protocol::kOcc3d; }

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
  switch (a) {
    case AbsentClass::kSkip:
      return "skip";
    case AbsentClass::kFull:
      return "full";
    case AbsentClass::kZero:
      return "zero";
    case AbsentClass::kNan:
      return "nan";
  }
  return "?";
}

std::optional<AbsentClass> AbsentClassFromName(std::string_view name) {
  for (AbsentClass a :
       {AbsentClass::kSkip, AbsentClass::kFull, AbsentClass::kZero, AbsentClass::kNan}) {
    if (name == AbsentClassName(a)) return a;
  }
  return std::nullopt;
}

std::string_view GeometryName(Geometry g) {
  return g == Geometry::kNotFree ? "not_free" : "classes_1_16";
}

std::vector<int> MiouClasses(Protocol p) {
  std::vector<int> c;
  for (int k = ReadsOcc3dLabels(p) ? 0 : 1; k <= 16; ++k) c.push_back(k);
  return c;
}

EvalSpec SpecFor(Protocol p) {
  EvalSpec s;
  s.protocol = p;
  s.miou_classes = MiouClasses(p);
  switch (p) {
    case Protocol::kGaussianFormer:  // misc/metric_util.py + dataset/transform_3d.py: gt != 0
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
    case Protocol::kGaussianWorld:  // utils/iou_eval.py IOUEvalBatch, eval.py
      s.ignore_label0 = true;
      s.geometry = Geometry::kClasses1To16;
      s.absent = AbsentClass::kZero;
      break;
    case Protocol::kSurroundOcc:  // datasets/evaluation_metrics.py evaluation_semantic
      s.zero_is_empty = true;
      s.absent = AbsentClass::kNan;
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
  if (zero_is_empty) {
    out += ", 0 is empty (ground-truth noise merged into empty)";
  } else if (ignore_gt_noise) {
    out += ", ground-truth noise (0) not scored";
  } else if (ignore_label0) {
    out += ", label 0 (gt noise, predicted 0) out of the class IoUs";
  } else {
    out += ", every label scored";
  }
  switch (absent) {
    case AbsentClass::kSkip:
      out += ", a class absent from gt and prediction left out";
      break;
    case AbsentClass::kFull:
      out += ", a class absent from the ground truth counts 100";
      break;
    case AbsentClass::kZero:
      out += ", a class absent from gt and prediction scores 0";
      break;
    case AbsentClass::kNan:
      out += ", a class absent from gt and prediction makes the mean NaN";
      break;
  }
  out += geometry == Geometry::kNotFree ? ", geometry: not free (17)"
                                        : ", geometry: classes 1-16 (0 and 17 empty)";
  return out;
}

std::vector<std::string_view> CommaParts(std::string_view text) {
  std::vector<std::string_view> parts;
  size_t pos = 0;
  while (pos <= text.size()) {
    size_t comma = text.find(',', pos);
    std::string_view part =
        text.substr(pos, comma == std::string_view::npos ? std::string_view::npos : comma - pos);
    while (!part.empty() && part.front() == ' ') part.remove_prefix(1);
    while (!part.empty() && part.back() == ' ') part.remove_suffix(1);
    parts.push_back(part);
    if (comma == std::string_view::npos) break;
    pos = comma + 1;
  }
  return parts;
}

StatusOr<std::vector<int>> ParseClassList(std::string_view text) {
  std::vector<int> out;
  for (std::string_view part : CommaParts(text)) {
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

// The mean of the classes' IoUs under the absent rule: NaN entries are left out (skip), or make
// the mean NaN (nan: numpy's np.mean); the other rules have none.
double Mean(const MetricSet& s, const std::vector<int>& classes, AbsentClass absent) {
  double sum = 0;
  int n = 0;
  for (int c : classes) {
    if (std::isnan(s.class_iou[c])) {
      if (absent == AbsentClass::kNan) return std::nan("");
      continue;
    }
    sum += s.class_iou[c];
    ++n;
  }
  return n == 0 ? std::nan("") : sum / n;
}

// IoU in percent of the counts, under the absent rule (`seen` = TP + FN).
double IouOf(int64_t tp, int64_t fp, int64_t fn, AbsentClass absent) {
  const int64_t seen = tp + fn, den = tp + fp + fn;
  switch (absent) {
    case AbsentClass::kFull:
      if (seen == 0) return 100.0;  // OccWorld / GaussianFormer: total_seen == 0 -> IoU 1
      break;
    case AbsentClass::kZero:  // GaussianWorld's iou_eval.py: union = tp + fp + fn + 1e-15
      return 100.0 * (static_cast<double>(tp) / (static_cast<double>(den) + 1e-15));
    case AbsentClass::kSkip:
    case AbsentClass::kNan:
      break;
  }
  return den == 0 ? std::nan("") : 100.0 * tp / den;
}

bool Occupied(int label, Geometry g) {
  return g == Geometry::kNotFree ? label != kOccupancyFree : label > 0 && label < kOccupancyFree;
}

}  // namespace

MetricSet MetricsFromConfusion(const ConfusionMatrix& m, const EvalSpec& spec) {
  MetricSet s;
  s.voxels = m.Total();
  // GaussianWorld's getStats: conf[:, ignore] = 0 and conf[:, :, ignore] = 0, the predicted
  // and the ground-truth 0 alike, before TP, FP and FN are read.
  const int skip = spec.ignore_label0 ? 0 : -1;
  for (int c = 0; c < kNumOccupancyValues; ++c) {
    int64_t tp = c == skip ? 0 : m.counts[c][c], fp = 0, fn = 0;
    for (int k = 0; k < kNumOccupancyValues && c != skip; ++k) {
      if (k == c || k == skip) continue;
      fp += m.counts[k][c];
      fn += m.counts[c][k];
    }
    s.class_iou[c] = IouOf(tp, fp, fn, spec.absent);
  }
  // Geometry over every voxel of the confusion (its rows are the scored voxels only).
  int64_t tp = 0, fp = 0, fn = 0;
  for (int g = 0; g < kNumOccupancyValues; ++g) {
    for (int q = 0; q < kNumOccupancyValues; ++q) {
      const bool go = Occupied(g, spec.geometry), po = Occupied(q, spec.geometry);
      if (go && po) tp += m.counts[g][q];
      if (!go && po) fp += m.counts[g][q];
      if (go && !po) fn += m.counts[g][q];
    }
  }
  if (spec.absent == AbsentClass::kZero) {  // the geometry IOUEvalBatch has the same 1e-15
    s.iou = IouOf(tp, fp, fn, AbsentClass::kZero);
  } else {
    s.iou = tp + fp + fn == 0 ? std::nan("") : 100.0 * tp / (tp + fp + fn);
  }
  s.miou = Mean(s, spec.miou_classes, spec.absent);
  std::vector<int> objects, rare;
  for (int c = 0; c < kNumObjectClasses; ++c) {
    objects.push_back(OccupancyLabel(ObjectClassAt(c)));
    if (IsRare(ObjectClassAt(c))) rare.push_back(OccupancyLabel(ObjectClassAt(c)));
  }
  s.object_miou = Mean(s, objects, spec.absent);
  s.rare_miou = Mean(s, rare, spec.absent);
  return s;
}

Status CheckEmptyLabelConvention(std::span<const uint8_t> pred, const EvalSpec& spec,
                                 const std::string& what) {
  int64_t zeros = 0, free = 0, first_free = -1;
  for (size_t v = 0; v < pred.size(); ++v) {
    zeros += pred[v] == 0;
    if (pred[v] == kOccupancyFree && free++ == 0) first_free = static_cast<int64_t>(v);
  }
  if (spec.zero_is_empty) {
    if (free == 0) return Status::Ok();
    return Status::InvalidArgument(
        what + ": " + std::to_string(free) + " voxels hold 17 (the first at voxel " +
        std::to_string(first_free) +
        "), a value SurroundOcc's predictions never hold (0 is empty there, 1..16 the "
        "classes): this file uses 17 for empty, as GaussianFormer and GaussianWorld do. "
        "--protocol surroundocc is SurroundOcc's own evaluation; GaussianFormer's metric, "
        "which this name used to mean, is --protocol gaussianformer, and GaussianWorld's own "
        "is --protocol gaussianworld");
  }
  if (free > 0 || pred.empty() || 2 * zeros < static_cast<int64_t>(pred.size())) {
    return Status::Ok();
  }
  char share[16];
  std::snprintf(share, sizeof share, "%.1f%%", 100.0 * zeros / pred.size());
  return Status::InvalidArgument(
      what + ": no voxel is 17 (free) and " + share +
      " are 0: a SurroundOcc-style prediction, whose empty label is 0; --protocol " +
      std::string(ProtocolName(spec.protocol)) +
      " reads 0 as noise (occupied) and would score it as almost entirely occupied. Score "
      "it with --protocol surroundocc (SurroundOcc's own evaluation), or write 17 for empty");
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
    // SurroundOcc's gt_to_voxel fills an np.zeros grid: noise and absent voxels are both 0.
    const int gs = spec_.zero_is_empty && g == 0 ? kOccupancyFree : g;
    const int ps = spec_.zero_is_empty && p == 0 ? kOccupancyFree : p;
    all.Add(gs, ps);
    if (is_near_[v]) near.Add(gs, ps);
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
  if (m.spec.absent == AbsentClass::kNan && std::isnan(m.all.miou)) {
    std::string absent;
    for (int c : classes) {
      if (std::isnan(m.all.class_iou[c])) absent += " " + std::string(OccupancyShortName(c));
    }
    out +=
        "mIoU undefined: absent from ground truth and prediction (0/0, and np.mean of a NaN "
        "is NaN):" +
        absent + "; --classes can leave them out\n";
  }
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

#include "trainer/occupancy_metrics.h"

#include <cmath>
#include <cstdio>

namespace visa::trainer {

std::string_view ProtocolName(Protocol p) {
  return p == Protocol::kSurroundOcc ? "surroundocc" : "occ3d";
}

std::optional<Protocol> ProtocolFromName(std::string_view name) {
  if (name == "surroundocc") return Protocol::kSurroundOcc;
  if (name == "occ3d") return Protocol::kOcc3d;
  return std::nullopt;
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

std::vector<int> MiouClasses(Protocol p) {
  std::vector<int> c;
  for (int k = p == Protocol::kSurroundOcc ? 1 : 0; k <= 16; ++k) c.push_back(k);
  return c;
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

MetricSet MetricsFromConfusion(const ConfusionMatrix& m, Protocol p) {
  MetricSet s;
  s.voxels = m.Total();
  for (int c = 0; c < kNumOccupancyValues; ++c) {
    int64_t tp = m.counts[c][c], fp = 0, fn = 0;
    for (int k = 0; k < kNumOccupancyValues; ++k) {
      if (k == c) continue;
      fp += m.counts[k][c];
      fn += m.counts[c][k];
    }
    int64_t den = tp + fp + fn;
    s.class_iou[c] = den == 0 ? std::nan("") : 100.0 * tp / den;
  }
  // Geometry: occupied = not free (17). Under SurroundOcc the gt noise rows are never added.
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
  s.miou = Mean(s, MiouClasses(p));
  std::vector<int> objects, rare;
  for (int c = 0; c < kNumObjectClasses; ++c) {
    objects.push_back(OccupancyLabel(ObjectClassAt(c)));
    if (IsRare(ObjectClassAt(c))) rare.push_back(OccupancyLabel(ObjectClassAt(c)));
  }
  s.object_miou = Mean(s, objects);
  s.rare_miou = Mean(s, rare);
  return s;
}

OccupancyEvaluator::OccupancyEvaluator(Protocol protocol, const GridSpec& grid,
                                       double near_radius_m)
    : protocol_(protocol), grid_(grid), is_near_(grid.VoxelCount()) {
  for (int i = 0; i < grid.dims.x(); ++i)
    for (int j = 0; j < grid.dims.y(); ++j) {
      Eigen::Vector3d c = grid.VoxelCenter(i, j, 0);
      bool near = std::hypot(c.x(), c.y()) <= near_radius_m;
      for (int k = 0; k < grid.dims.z(); ++k) is_near_[grid.Flat(i, j, k)] = near;
    }
}

Status OccupancyEvaluator::Add(std::span<const uint8_t> gt, std::span<const uint8_t> pred,
                               std::span<const uint8_t> mask) {
  const size_t n = static_cast<size_t>(grid_.VoxelCount());
  if (gt.size() != n || pred.size() != n) {
    return Status::InvalidArgument("evaluator: ground truth has " + std::to_string(gt.size()) +
                                   " and prediction " + std::to_string(pred.size()) +
                                   " voxels, the grid " + std::to_string(n));
  }
  const bool occ3d = protocol_ == Protocol::kOcc3d;
  if (occ3d && mask.size() != n) {
    return Status::InvalidArgument("evaluator: the occ3d protocol needs mask_camera");
  }
  ConfusionMatrix all, near;
  for (size_t v = 0; v < n; ++v) {
    const int g = gt[v], p = pred[v];
    if (g >= kNumOccupancyValues || p >= kNumOccupancyValues) {
      return Status::InvalidArgument("evaluator: label " + std::to_string(std::max(g, p)) +
                                     " at voxel " + std::to_string(v) + " is not 0..17");
    }
    if (occ3d ? mask[v] == 0 : g == 0) continue;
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
  m.protocol = protocol_;
  m.frames = frames_;
  m.all = MetricsFromConfusion(all_, protocol_);
  m.near = MetricsFromConfusion(near_, protocol_);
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
  std::vector<int> classes = MiouClasses(m.protocol);
  const int w = 11;
  std::string out;
  char line[256];
  std::snprintf(line, sizeof line, "protocol %s: %lld frames, %lld voxels evaluated (%s)\n",
                std::string(ProtocolName(m.protocol)).c_str(), static_cast<long long>(m.frames),
                static_cast<long long>(m.all.voxels),
                m.protocol == Protocol::kSurroundOcc ? "noise ignored, mIoU over 16 classes"
                                                     : "camera mask, mIoU over 17 classes");
  out += line;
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

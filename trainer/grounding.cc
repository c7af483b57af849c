#include "trainer/grounding.h"

#include <algorithm>
#include <cmath>
#include <numeric>

#include "trainer/det_random.h"

namespace visa::trainer {
namespace {

// Partial Fisher-Yates: the first `k` entries become a uniform sample without replacement.
template <typename T>
void PartialShuffle(std::vector<T>* v, int k, uint64_t seed) {
  DetRandom rng(seed);
  const int n = static_cast<int>(v->size());
  for (int i = 0; i < k && i < n - 1; ++i) {
    int j = i + static_cast<int>(rng.Below(static_cast<uint64_t>(n - i)));
    std::swap((*v)[i], (*v)[j]);
  }
}

template <typename T>
void Sample(std::vector<T>* v, const VisaOptions& o, uint64_t seed, int* n_inst, int* n_graph) {
  const int n = static_cast<int>(v->size());
  const int cap_inst = std::max(o.max_instance_voxels, 1);
  const int cap_graph = std::max(std::min(o.max_graph_voxels, cap_inst), 1);
  if (n > cap_graph) {
    PartialShuffle(v, std::min(n, cap_inst), seed);
    if (n > cap_inst) v->resize(cap_inst);
  }
  *n_inst = static_cast<int>(v->size());
  *n_graph = std::min(*n_inst, cap_graph);
}

// The index range [first, last] per axis of the voxel centres inside the bounds of `box`;
// false when it is empty (also for NaN bounds).
bool CenterRange(const GridSpec& grid, const OrientedBox& box, int first[3], int last[3]) {
  Eigen::Vector3d lo, hi;
  box.Bounds(&lo, &hi);
  // Index range of the voxel centers inside [lo, hi]: center = (i + 0.5) * size + min.
  for (int a = 0; a < 3; ++a) {
    double f = std::ceil((lo[a] - grid.min[a]) / grid.voxel_size[a] - 0.5);
    double l = std::floor((hi[a] - grid.min[a]) / grid.voxel_size[a] - 0.5);
    first[a] = static_cast<int>(std::max(0.0, f));
    last[a] = static_cast<int>(std::min<double>(grid.dims[a] - 1, l));
    if (!(f <= l) || first[a] > last[a]) return false;
  }
  return true;
}

}  // namespace

bool OutsideGrid(const GridSpec& grid, const OrientedBox& box, const VisaOptions& o) {
  int first[3], last[3];
  return !CenterRange(grid, box.Scaled(o.box_scale), first, last);
}

void SampleVoxels(std::vector<int64_t>* voxels, const VisaOptions& o, uint64_t seed, int* n_inst,
                  int* n_graph) {
  Sample(voxels, o, seed, n_inst, n_graph);
}

std::vector<int> SampleRows(int n, const VisaOptions& o, uint64_t seed, int* n_inst, int* n_graph) {
  std::vector<int> rows(std::max(n, 0));
  std::iota(rows.begin(), rows.end(), 0);
  Sample(&rows, o, seed, n_inst, n_graph);
  return rows;
}

GroundedBox GroundBox(const GridSpec& grid, std::span<const uint8_t> labels,
                      const OrientedBox& box_in, ObjectClass cls, const VisaOptions& o,
                      uint64_t sample_seed) {
  GroundedBox g;
  if (static_cast<int64_t>(labels.size()) != grid.VoxelCount()) return g;
  const OrientedBox box = box_in.Scaled(o.box_scale);
  int first[3], last[3];
  if (!CenterRange(grid, box, first, last)) {
    g.outside_grid = true;
    return g;
  }
  // Box-frame coordinates of the voxel centers, stepped incrementally: local(i, j, k) =
  // R^T (center(i, j, k) - c) = base + i di + j dj + k dk.
  const Eigen::Matrix3d rt = box.rotation.normalized().toRotationMatrix().transpose();
  const Eigen::Vector3d half(0.5 * box.length(), 0.5 * box.width(), 0.5 * box.height());
  const Eigen::Vector3d di = rt.col(0) * grid.voxel_size.x();
  const Eigen::Vector3d dj = rt.col(1) * grid.voxel_size.y();
  const Eigen::Vector3d dk = rt.col(2) * grid.voxel_size.z();
  const Eigen::Vector3d base = rt * (grid.VoxelCenter(first[0], first[1], first[2]) - box.center);
  const int want = OccupancyLabel(cls);
  const int nk = last[2] - first[2] + 1;
  g.visited = static_cast<int64_t>(last[0] - first[0] + 1) * (last[1] - first[1] + 1) * nk;
  for (int i = first[0]; i <= last[0]; ++i) {
    for (int j = first[1]; j <= last[1]; ++j) {
      Eigen::Vector3d local = base + (i - first[0]) * di + (j - first[1]) * dj;
      const int64_t column = grid.Flat(i, j, first[2]);
      for (int k = 0; k < nk; ++k, local += dk) {
        if (std::abs(local.x()) > half.x() || std::abs(local.y()) > half.y() ||
            std::abs(local.z()) > half.z()) {
          continue;
        }
        const int64_t flat = column + k;
        const int label = labels[flat];
        bool keep = o.label_filter == LabelFilter::kNone ||
                    (o.label_filter == LabelFilter::kOccupied && label != kOccupancyFree) ||
                    (o.label_filter == LabelFilter::kSameClass && label == want);
        if (keep) g.voxels.push_back(flat);
      }
    }
  }
  g.matched = static_cast<int>(g.voxels.size());
  if (g.matched < o.min_voxels || g.matched == 0) {
    g.voxels.clear();
    return g;
  }
  g.grounded = true;
  SampleVoxels(&g.voxels, o, sample_seed, &g.n_inst, &g.n_graph);
  return g;
}

OrientedBox JitterBox(const OrientedBox& box, const VisaOptions& o, uint64_t seed) {
  DetRandom rng(seed);
  OrientedBox out = box;
  for (int a = 0; a < 3; ++a) out.center[a] += o.jitter_translation_m * rng.Normal();
  double yaw = o.jitter_yaw_rad * rng.Normal();
  out.rotation = (Eigen::Quaterniond(Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ())) *
                  box.rotation.normalized())
                     .normalized();
  for (int a = 0; a < 3; ++a) out.size[a] *= std::max(0.1, 1.0 + o.jitter_scale * rng.Normal());
  return out;
}

}  // namespace visa::trainer

#include "trainer/rollout.h"

#include <cmath>

#include "core/taxonomy.h"

namespace visa::trainer {

WarpedGrid WarpToFrame(std::span<const uint8_t> pred, const GridSpec& grid,
                       const RigidTransform& target_to_source) {
  WarpedGrid w;
  const int64_t n = grid.VoxelCount();
  w.labels.assign(n, kOccupancyFree);
  w.scored.assign(n, 0);
  // Source voxel index along each axis: floor((p - min) / size), in range.
  const Eigen::Vector3d inv = grid.voxel_size.cwiseInverse();
  for (int i = 0; i < grid.dims.x(); ++i) {
    for (int j = 0; j < grid.dims.y(); ++j) {
      for (int k = 0; k < grid.dims.z(); ++k) {
        const Eigen::Vector3d p = target_to_source.Apply(grid.VoxelCenter(i, j, k));
        const Eigen::Vector3d f = (p - grid.min).cwiseProduct(inv);
        const double si = std::floor(f.x()), sj = std::floor(f.y()), sk = std::floor(f.z());
        if (si < 0 || sj < 0 || sk < 0 || si >= grid.dims.x() || sj >= grid.dims.y() ||
            sk >= grid.dims.z()) {
          continue;
        }
        const int64_t v = grid.Flat(i, j, k);
        w.labels[v] =
            pred[grid.Flat(static_cast<int>(si), static_cast<int>(sj), static_cast<int>(sk))];
        w.scored[v] = 1;
        ++w.scored_count;
      }
    }
  }
  return w;
}

}  // namespace visa::trainer

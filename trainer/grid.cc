#include "trainer/grid.h"

#include <cmath>

namespace visa::trainer {

std::optional<Eigen::Vector3i> GridSpec::VoxelOf(const Eigen::Vector3d& p) const {
  Eigen::Vector3i v;
  for (int a = 0; a < 3; ++a) {
    double f = std::floor((p[a] - min[a]) / voxel_size[a]);
    if (!(f >= 0 && f < dims[a])) return std::nullopt;
    v[a] = static_cast<int>(f);
  }
  return v;
}

const GridSpec& Occ3dGrid() {
  static const GridSpec kSpec{
      "occ3d", {200, 200, 16}, {-40, -40, -1}, {0.4, 0.4, 0.4}, OccupancyFrame::kEgo};
  return kSpec;
}

const GridSpec& SurroundOccGrid() {
  static const GridSpec kSpec{
      "surroundocc", {200, 200, 16}, {-50, -50, -5}, {0.5, 0.5, 0.5}, OccupancyFrame::kLidarTop};
  return kSpec;
}

}  // namespace visa::trainer

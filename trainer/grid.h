// Occupancy grid specifications of the two benchmarks (their label files:
// trainer/occupancy_labels.h).
//
//   const GridSpec& g = Occ3dGrid();          // 200x200x16, 0.4 m, ego frame
//   Eigen::Vector3d c = g.VoxelCenter(i, j, k);  // (idx + 0.5) * size + min
//   std::optional<Eigen::Vector3i> v = g.VoxelOf(p);
//
// Thread safety: immutable values.
#ifndef VISA_TRAINER_GRID_H_
#define VISA_TRAINER_GRID_H_

#include <Eigen/Core>
#include <optional>
#include <string_view>

namespace visa::trainer {

enum class OccupancyFrame { kEgo, kLidarTop };

struct GridSpec {
  std::string_view name;
  Eigen::Vector3i dims;        // voxels along x, y, z
  Eigen::Vector3d min;         // metres
  Eigen::Vector3d voxel_size;  // metres
  OccupancyFrame frame;

  Eigen::Vector3d VoxelCenter(int i, int j, int k) const {
    return (Eigen::Vector3d(i, j, k).array() + 0.5).matrix().cwiseProduct(voxel_size) + min;
  }
  // The voxel holding point p (in the grid's frame), or nullopt outside the grid.
  std::optional<Eigen::Vector3i> VoxelOf(const Eigen::Vector3d& p) const;
  // Flat index in [x, y, z] C order, as the label arrays store it.
  int64_t Flat(int i, int j, int k) const {
    return (static_cast<int64_t>(i) * dims.y() + j) * dims.z() + k;
  }
  int64_t VoxelCount() const { return static_cast<int64_t>(dims.x()) * dims.y() * dims.z(); }
};

// Occ3D-nuScenes (OccWorld): [-40,-40,-1] to [40,40,5.4], 0.4 m, ego frame.
const GridSpec& Occ3dGrid();
// SurroundOcc (GaussianFormer, GaussianWorld): [-50,-50,-5] to [50,50,3], 0.5 m, LIDAR_TOP.
const GridSpec& SurroundOccGrid();

}  // namespace visa::trainer

#endif  // VISA_TRAINER_GRID_H_

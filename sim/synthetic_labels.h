// Occupancy labels of one synthetic sample in both benchmark formats (as
// trainer/occupancy_labels.h reads them): Occ3D gts/<scene>/<sample>/labels.npz (ego frame, 0.4 m,
// uint8 semantics / mask_lidar / mask_camera of 200x200x16) and SurroundOcc
// nuscenes_occ/samples/<LIDAR_TOP basename>.npy (LIDAR_TOP frame, 0.5 m, int64 (N,4) of
// x, y, z index and label, free voxels left out). Object voxels: centres inside a box get the
// box's class label (0 for categories that are not audited); a box holding no voxel centre
// marks the voxel of its centre. Stuff from StuffLabel; the rest is 17 (free).
// mask_camera: voxels whose centre some camera sees; mask_lidar: voxels within 40 m of the ego.
// Errors: INTERNAL naming the file. Thread safety: pure.
#ifndef VISA_SIM_SYNTHETIC_LABELS_H_
#define VISA_SIM_SYNTHETIC_LABELS_H_

#include <cstdint>
#include <string>
#include <vector>

#include "core/status.h"
#include "sim/synthetic_world.h"

namespace visa::sim {

struct LabelGrid {
  Eigen::Vector3d min, voxel;  // metres
  int nx = 200, ny = 200, nz = 16;
};
LabelGrid Occ3dLabelGrid();        // [-40,-40,-1], 0.4 m
LabelGrid SurroundOccLabelGrid();  // [-50,-50,-5], 0.5 m

// Labels in [x, y, z] C order of a grid whose frame maps to global by `frame_to_global`.
std::vector<uint8_t> LabelVoxels(const SampleToRender& s, const LabelGrid& g,
                                 const nuscenes::Pose& frame_to_global);

Status WriteOccupancyLabels(const SampleToRender& s, const nuscenes::Pose& lidar_to_ego,
                            const std::string& out_dir);

}  // namespace visa::sim

#endif  // VISA_SIM_SYNTHETIC_LABELS_H_

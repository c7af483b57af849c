// World-state rollout: the semantic occupancy predicted at time t, moved into the grid frame of a
// later sample t+k with the known ego motion, so that it can be scored against the labels of
// t+k (the paper's rollout figure). The world is taken as static: every predicted voxel keeps
// its label and its place in the world; only the ego moves.
//
//   RigidTransform t_to_src = ...;  // a point in the grid frame at t+k -> the grid frame at t
//   WarpedGrid w = WarpToFrame(pred_t, Occ3dGrid(), t_to_src);
//   evaluator.Add(gt_tk, w.labels, mask_tk, w.scored);   // voxels without a source not scored
//
// Nearest-voxel resampling, pulled from the target side: each voxel center of the target grid
// is mapped into the source grid and takes the label of the source voxel that holds it. A target
// voxel whose center falls outside the source grid has no source and is not scored.
//
// Thread safety: pure functions.
#ifndef VISA_TRAINER_ROLLOUT_H_
#define VISA_TRAINER_ROLLOUT_H_

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstdint>
#include <span>
#include <vector>

#include "trainer/grid.h"

namespace visa::trainer {

// p_source = rotation * p_target + translation.
struct RigidTransform {
  Eigen::Matrix3d rotation = Eigen::Matrix3d::Identity();
  Eigen::Vector3d translation = Eigen::Vector3d::Zero();

  Eigen::Vector3d Apply(const Eigen::Vector3d& p) const { return rotation * p + translation; }
};

struct WarpedGrid {
  std::vector<uint8_t> labels;  // grid.VoxelCount(); free (17) where there is no source
  std::vector<uint8_t> scored;  // 1 where the voxel has a source in the predicted grid
  int64_t scored_count = 0;
};

// `pred` holds grid.VoxelCount() labels of the source frame. The caller checks the size.
WarpedGrid WarpToFrame(std::span<const uint8_t> pred, const GridSpec& grid,
                       const RigidTransform& target_to_source);

}  // namespace visa::trainer

#endif  // VISA_TRAINER_ROLLOUT_H_

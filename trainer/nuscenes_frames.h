// Training frames from the nuScenes tables (nuscenes/): a sample's annotated boxes of the
// 10 object classes, transformed into the occupancy frame at that sample (the frames of the
// label files, trainer/occupancy_labels.h):
//   OccupancyFrame::kEgo       the ego frame at the LIDAR_TOP key frame's ego pose (Occ3D)
//   OccupancyFrame::kLidarTop  the LIDAR_TOP sensor frame (SurroundOcc)
// Box index = the annotation's position in its sample (the fallback audit key uses it, so it
// counts the boxes without an object class too); instance token = the annotation's instance.
//
//   Frame f = FrameFromSample(*dataset, sample_index, Occ3dGrid().frame);
//
// Tracked boxes in place of the annotations: the dataset of tracks/tracked_dataset.h
// (ReadTrackedDataset), whose instances carry the tracks' keys (Dataset::InstanceKey).
//
// Thread safety: pure function over an immutable dataset.
#ifndef VISA_TRAINER_NUSCENES_FRAMES_H_
#define VISA_TRAINER_NUSCENES_FRAMES_H_

#include "nuscenes/dataset.h"
#include "trainer/frame.h"
#include "trainer/grid.h"
#include "trainer/rollout.h"

namespace visa::trainer {

// INVALID_ARGUMENT when the sample index is out of range or the sample has no LIDAR_TOP.
StatusOr<Frame> FrameFromSample(const nuscenes::Dataset& ds, int sample, OccupancyFrame frame);

// The pose of the occupancy grid's frame at a sample, as grid frame -> global: the ego pose of
// its LIDAR_TOP key frame (kEgo), times LIDAR_TOP's calibration (kLidarTop). INVALID_ARGUMENT
// as FrameFromSample.
StatusOr<nuscenes::Pose> GridPoseAt(const nuscenes::Dataset& ds, int sample, OccupancyFrame frame);

// The transform that takes a point of the grid frame at `target` to the grid frame at `source`
// (through the global frame), as WarpToFrame wants it to roll `source`'s prediction forward.
RigidTransform TargetToSource(const nuscenes::Pose& target_to_global,
                              const nuscenes::Pose& source_to_global);

// The sample `k` key frames after `sample` in the same scene, or -1 past the scene's end.
int SampleAfter(const nuscenes::Dataset& ds, int sample, int k);

}  // namespace visa::trainer

#endif  // VISA_TRAINER_NUSCENES_FRAMES_H_

// Training frames from the nuScenes tables (client/nuscenes): a sample's annotated boxes of the
// 10 object classes, transformed into the occupancy frame at that sample (reference doc,
// "Occupancy labels"):
//   OccupancyFrame::kEgo       the ego frame at the LIDAR_TOP key frame's ego pose (Occ3D)
//   OccupancyFrame::kLidarTop  the LIDAR_TOP sensor frame (SurroundOcc)
// Box index = the annotation's position in its sample (the fallback audit key uses it, so it
// counts the boxes without an object class too); instance token = the annotation's instance.
//
//   Frame f = FrameFromSample(*dataset, sample_index, Occ3dGrid().frame);
//
// Thread safety: pure function over an immutable dataset.
#ifndef VISA_TRAINER_NUSCENES_FRAMES_H_
#define VISA_TRAINER_NUSCENES_FRAMES_H_

#include "client/nuscenes/dataset.h"
#include "trainer/frame.h"
#include "trainer/grid.h"

namespace visa::trainer {

// INVALID_ARGUMENT when the sample index is out of range or the sample has no LIDAR_TOP.
StatusOr<Frame> FrameFromSample(const nuscenes::Dataset& ds, int sample, OccupancyFrame frame);

}  // namespace visa::trainer

#endif  // VISA_TRAINER_NUSCENES_FRAMES_H_

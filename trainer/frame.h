// One training frame as the trainer sees it: the annotated boxes of a sample, already in the
// occupancy grid's frame (ego for Occ3D, LIDAR_TOP for SurroundOcc), with the keys that match
// them to their audits.
//
// Thread safety: plain values.
#ifndef VISA_TRAINER_FRAME_H_
#define VISA_TRAINER_FRAME_H_

#include <string>
#include <vector>

#include "core/taxonomy.h"
#include "trainer/oriented_box.h"

namespace visa::trainer {

struct FrameBox {
  std::string instance_token;           // "" when the dataset has none
  int box_index = -1;                   // index of the box within its sample (the fallback key)
  ObjectClass cls = ObjectClass::kCar;  // y_i^obj: the annotated object class
  OrientedBox box;                      // grid frame
};

struct Frame {
  std::string scene_token;
  std::string sample_token;
  int frame_index = -1;  // index of the sample within its scene
  std::vector<FrameBox> boxes;
};

}  // namespace visa::trainer

#endif  // VISA_TRAINER_FRAME_H_

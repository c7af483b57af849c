// Small hand-made scenes for the reader and selection tests (test-only helpers).
#ifndef VISA_NUSCENES_TEST_SCENES_H_
#define VISA_NUSCENES_TEST_SCENES_H_

#include <Eigen/Geometry>

#include "nuscenes/geometry.h"

namespace visa::nuscenes {

// An upright box at (x, y) in the global frame with heading yaw (radians).
inline Box3D Upright(double x, double y, double w, double l, double h, double yaw = 0) {
  Box3D b;
  b.center = {x, y, h / 2};
  b.size = {w, l, h};
  b.orientation = Eigen::Quaterniond(Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()));
  return b;
}

}  // namespace visa::nuscenes

#endif  // VISA_NUSCENES_TEST_SCENES_H_

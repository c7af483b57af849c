// An oriented 3D box in the occupancy grid's frame, with the nuScenes devkit's conventions
// (nuscenes/geometry.h): size is (w, l, h) = width across, length along the heading, height; the
// box frame has x forward (length), y left (width), z up (height); the rotation takes box-frame
// vectors into the grid frame.
//
//   OrientedBox b{center, {w, l, h}, Eigen::Quaterniond(Eigen::AngleAxisd(yaw,
//   Vector3d::UnitZ()))}; b.Scaled(1.05).Contains(p);   // inclusive on the faces, like the
//   devkit's points_in_box
//
// Thread safety: plain value.
#ifndef VISA_TRAINER_ORIENTED_BOX_H_
#define VISA_TRAINER_ORIENTED_BOX_H_

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <array>

namespace visa::trainer {

struct OrientedBox {
  Eigen::Vector3d center = Eigen::Vector3d::Zero();
  Eigen::Vector3d size = Eigen::Vector3d::Zero();  // w, l, h (metres)
  // Spell it out in aggregate initialization: `{}` there is Eigen's default constructor, which
  // leaves the coefficients uninitialized, not this default.
  Eigen::Quaterniond rotation = Eigen::Quaterniond::Identity();

  double width() const { return size.x(); }
  double length() const { return size.y(); }
  double height() const { return size.z(); }

  // The same box with every side multiplied by `factor` about its center.
  OrientedBox Scaled(double factor) const { return {center, size * factor, rotation}; }
  // Whether p (grid frame) lies inside or on the box.
  bool Contains(const Eigen::Vector3d& p) const;
  // The eight corners in the devkit's order (first four face forward).
  std::array<Eigen::Vector3d, 8> Corners() const;
  // The axis-aligned bounds of the corners.
  void Bounds(Eigen::Vector3d* lo, Eigen::Vector3d* hi) const;
};

}  // namespace visa::trainer

#endif  // VISA_TRAINER_ORIENTED_BOX_H_

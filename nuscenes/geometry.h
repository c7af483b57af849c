// nuScenes geometry, exactly as the nuScenes devkit does it:
// poses (ego_pose: ego -> global; calibrated_sensor: sensor -> ego), 3D boxes and their
// corners in devkit order, projection into a camera, the devkit's tight 2D box (convex hull of
// the corners in front of the camera, cut by the image rectangle) and the visible-corner count.
//
//   Box3D cam = ToFrame(ToFrame(global_box, ego_pose), camera_pose);   // global -> ego -> camera
//   CameraView v = ProjectBox(cam, intrinsic, 1600, 900);
//   if (v.tight && v.visible_corners >= 2) { ... }
//
// Quaternions are Eigen's (constructed from the table's w, x, y, z). Sizes are w, l, h.
// Thread safety: pure functions on values.
#ifndef VISA_NUSCENES_GEOMETRY_H_
#define VISA_NUSCENES_GEOMETRY_H_

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <array>
#include <optional>

#include "core/records.h"

namespace visa::nuscenes {

// A rigid transform from a child frame to its parent: p_parent = rotation * p_child + translation.
struct Pose {
  Eigen::Quaterniond rotation = Eigen::Quaterniond::Identity();
  Eigen::Vector3d translation = Eigen::Vector3d::Zero();

  Eigen::Vector3d ToParent(const Eigen::Vector3d& p) const { return rotation * p + translation; }
  // p_child = R^T (p_parent - t)
  Eigen::Vector3d ToChild(const Eigen::Vector3d& p) const {
    return rotation.conjugate() * (p - translation);
  }
  // The pose of `child` (given relative to this frame) relative to this frame's parent.
  Pose Then(const Pose& child) const {
    return {rotation * child.rotation, rotation * child.translation + translation};
  }
};

// An oriented 3D box: x forward (length), y left (width), z up (height) in its own frame.
struct Box3D {
  Eigen::Vector3d center = Eigen::Vector3d::Zero();
  Eigen::Vector3d size = Eigen::Vector3d::Ones();  // w, l, h
  Eigen::Quaterniond orientation = Eigen::Quaterniond::Identity();

  double width() const { return size.x(); }
  double length() const { return size.y(); }
  double height() const { return size.z(); }
};

// The devkit's 8 corners: x = l/2*[1,1,1,1,-1,-1,-1,-1], y = w/2*[1,-1,-1,1,1,-1,-1,1],
// z = h/2*[1,1,-1,-1,1,1,-1,-1]; rotated, then shifted by the center. Corners 0-3 face forward.
std::array<Eigen::Vector3d, 8> BoxCorners(const Box3D& box);

// The box expressed in the child frame of `pose` (box given in the parent frame):
// center' = R^T (c - t), q' = q_pose^-1 * q_box.
Box3D ToFrame(const Box3D& box, const Pose& pose);
// The inverse: a box given in the child frame of `pose`, expressed in its parent frame.
Box3D FromFrame(const Box3D& box, const Pose& pose);

// Devkit points_in_box: p - corner0 projected on the edges corner0->corner4 (x),
// corner0->corner1 (y) and corner0->corner3 (z), each within [0, |edge|^2].
bool PointInBox(const Box3D& box, const Eigen::Vector3d& p);

// Pinhole projection [u, v, 1] ~ K p (p in the camera frame, depth = p.z, must be non-zero).
Eigen::Vector2d Project(const Eigen::Matrix3d& intrinsic, const Eigen::Vector3d& p_cam);

// What a camera sees of a box given in its frame.
struct CameraView {
  // The devkit tight box: hull of the projections of the corners with depth > 0, intersected
  // with [0, width] x [0, height]; nullopt when no corner is in front or the hull misses the
  // image (or has no area).
  std::optional<Box2D> tight;
  // Corners with 0 < u < width, 0 < v < height and depth > 1 m (the devkit's "visible").
  int visible_corners = 0;
  double depth = 0;  // depth of the box center (camera z), metres
};
CameraView ProjectBox(const Box3D& box_cam, const Eigen::Matrix3d& intrinsic, int width,
                      int height);

}  // namespace visa::nuscenes

#endif  // VISA_NUSCENES_GEOMETRY_H_

#include "trainer/oriented_box.h"

#include <cmath>

namespace visa::trainer {

bool OrientedBox::Contains(const Eigen::Vector3d& p) const {
  Eigen::Vector3d local = rotation.normalized().conjugate() * (p - center);
  return std::abs(local.x()) <= 0.5 * length() && std::abs(local.y()) <= 0.5 * width() &&
         std::abs(local.z()) <= 0.5 * height();
}

std::array<Eigen::Vector3d, 8> OrientedBox::Corners() const {
  static constexpr double kX[8] = {1, 1, 1, 1, -1, -1, -1, -1};
  static constexpr double kY[8] = {1, -1, -1, 1, 1, -1, -1, 1};
  static constexpr double kZ[8] = {1, 1, -1, -1, 1, 1, -1, -1};
  std::array<Eigen::Vector3d, 8> out;
  for (int i = 0; i < 8; ++i) {
    Eigen::Vector3d local(0.5 * length() * kX[i], 0.5 * width() * kY[i], 0.5 * height() * kZ[i]);
    out[i] = rotation * local + center;
  }
  return out;
}

void OrientedBox::Bounds(Eigen::Vector3d* lo, Eigen::Vector3d* hi) const {
  // Half extents of the rotated box along the grid axes: |R| * half size.
  Eigen::Matrix3d r = rotation.normalized().toRotationMatrix().cwiseAbs();
  Eigen::Vector3d half = r * Eigen::Vector3d(0.5 * length(), 0.5 * width(), 0.5 * height());
  *lo = center - half;
  *hi = center + half;
}

}  // namespace visa::trainer

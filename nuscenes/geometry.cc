#include "nuscenes/geometry.h"

#include <algorithm>
#include <vector>

namespace visa::nuscenes {
namespace {

using Point = Eigen::Vector2d;

double Cross(const Point& o, const Point& a, const Point& b) {
  return (a.x() - o.x()) * (b.y() - o.y()) - (a.y() - o.y()) * (b.x() - o.x());
}

// Andrew's monotone chain; counter-clockwise, no collinear points. Fewer than 3 points are
// returned as they are (after de-duplication).
std::vector<Point> ConvexHull(std::vector<Point> pts) {
  std::sort(pts.begin(), pts.end(), [](const Point& a, const Point& b) {
    return a.x() < b.x() || (a.x() == b.x() && a.y() < b.y());
  });
  pts.erase(std::unique(pts.begin(), pts.end()), pts.end());
  if (pts.size() < 3) return pts;
  std::vector<Point> h(2 * pts.size());
  size_t k = 0;
  for (const Point& p : pts) {
    while (k >= 2 && Cross(h[k - 2], h[k - 1], p) <= 0) --k;
    h[k++] = p;
  }
  for (size_t i = pts.size() - 1, t = k + 1; i-- > 0;) {
    while (k >= t && Cross(h[k - 2], h[k - 1], pts[i]) <= 0) --k;
    h[k++] = pts[i];
  }
  h.resize(k - 1);
  return h;
}

// Sutherland-Hodgman against one axis-aligned half plane: keep coord(axis) >= bound (keep_ge)
// or <= bound.
std::vector<Point> ClipHalfPlane(const std::vector<Point>& poly, int axis, double bound,
                                 bool keep_ge) {
  std::vector<Point> out;
  if (poly.empty()) return out;
  auto inside = [&](const Point& p) { return keep_ge ? p[axis] >= bound : p[axis] <= bound; };
  for (size_t i = 0; i < poly.size(); ++i) {
    const Point& a = poly[(i + poly.size() - 1) % poly.size()];
    const Point& b = poly[i];
    bool ia = inside(a), ib = inside(b);
    if (ia != ib) {
      double t = (bound - a[axis]) / (b[axis] - a[axis]);
      out.push_back(a + t * (b - a));
    }
    if (ib) out.push_back(b);
  }
  return out;
}

}  // namespace

std::array<Eigen::Vector3d, 8> BoxCorners(const Box3D& box) {
  static constexpr double kX[8] = {1, 1, 1, 1, -1, -1, -1, -1};
  static constexpr double kY[8] = {1, -1, -1, 1, 1, -1, -1, 1};
  static constexpr double kZ[8] = {1, 1, -1, -1, 1, 1, -1, -1};
  const Eigen::Matrix3d r = box.orientation.toRotationMatrix();
  std::array<Eigen::Vector3d, 8> c;
  for (int i = 0; i < 8; ++i) {
    Eigen::Vector3d local(box.length() / 2 * kX[i], box.width() / 2 * kY[i],
                          box.height() / 2 * kZ[i]);
    c[i] = r * local + box.center;
  }
  return c;
}

Box3D ToFrame(const Box3D& box, const Pose& pose) {
  Box3D b = box;
  b.center = pose.ToChild(box.center);
  b.orientation = pose.rotation.conjugate() * box.orientation;
  return b;
}

Box3D FromFrame(const Box3D& box, const Pose& pose) {
  Box3D b = box;
  b.center = pose.ToParent(box.center);
  b.orientation = pose.rotation * box.orientation;
  return b;
}

bool PointInBox(const Box3D& box, const Eigen::Vector3d& p) {
  const auto c = BoxCorners(box);
  const Eigen::Vector3d v = p - c[0];
  const Eigen::Vector3d axes[3] = {c[4] - c[0], c[1] - c[0], c[3] - c[0]};
  for (const Eigen::Vector3d& e : axes) {
    double d = v.dot(e);
    if (d < 0 || d > e.squaredNorm()) return false;
  }
  return true;
}

Eigen::Vector2d Project(const Eigen::Matrix3d& intrinsic, const Eigen::Vector3d& p_cam) {
  Eigen::Vector3d q = intrinsic * p_cam;
  return {q.x() / q.z(), q.y() / q.z()};
}

CameraView ProjectBox(const Box3D& box_cam, const Eigen::Matrix3d& intrinsic, int width,
                      int height) {
  CameraView v;
  v.depth = box_cam.center.z();
  std::vector<Point> front;
  front.reserve(8);
  for (const Eigen::Vector3d& c : BoxCorners(box_cam)) {
    if (c.z() <= 0) continue;
    Point uv = Project(intrinsic, c);
    front.push_back(uv);
    if (c.z() > 1.0 && uv.x() > 0 && uv.x() < width && uv.y() > 0 && uv.y() < height) {
      ++v.visible_corners;
    }
  }
  if (front.empty()) return v;
  std::vector<Point> poly = ConvexHull(std::move(front));
  if (poly.size() < 3) return v;
  poly = ClipHalfPlane(poly, 0, 0.0, true);
  poly = ClipHalfPlane(poly, 0, width, false);
  poly = ClipHalfPlane(poly, 1, 0.0, true);
  poly = ClipHalfPlane(poly, 1, height, false);
  if (poly.size() < 3) return v;
  Box2D b{poly[0].x(), poly[0].y(), poly[0].x(), poly[0].y()};
  for (const Point& p : poly) {
    b.x0 = std::min(b.x0, p.x());
    b.x1 = std::max(b.x1, p.x());
    b.y0 = std::min(b.y0, p.y());
    b.y1 = std::max(b.y1, p.y());
  }
  if (b.width() <= 0 || b.height() <= 0) return v;
  v.tight = b;
  return v;
}

}  // namespace visa::nuscenes

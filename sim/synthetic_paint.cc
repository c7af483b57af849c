#include "sim/synthetic_paint.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "sim/appearance.h"

namespace visa::sim {
namespace {

using nuscenes::Box3D;

constexpr double kNear = 0.1;

cv::Vec3b BgrPixel(const std::array<uint8_t, 3>& rgb) { return {rgb[2], rgb[1], rgb[0]}; }

// Ground colour at a global point: road dark, sidewalk light, terrain greyish green; all below
// the background saturation limit.
cv::Vec3b GroundColor(double x, double y) {
  const double d = std::fabs(y - RoadCenter(x));
  const double stripe = std::fmod(std::fabs(x), 6.0) < 3 && std::fabs(d - 0.0) < 0.12 ? 1 : 0;
  if (d < 7) return BgrPixel(HsvToRgb(220, 0.05, stripe ? 0.85 : 0.33));
  if (d < 10) return BgrPixel(HsvToRgb(40, 0.08, 0.62));
  if (d < 27) return BgrPixel(HsvToRgb(90, 0.2, 0.45));
  return BgrPixel(HsvToRgb(30, 0.12, 0.55));
}

// Clips a 3D polygon (camera frame) to z >= kNear.
std::vector<Eigen::Vector3d> ClipNear(const std::vector<Eigen::Vector3d>& poly) {
  std::vector<Eigen::Vector3d> out;
  for (size_t i = 0; i < poly.size(); ++i) {
    const Eigen::Vector3d& a = poly[(i + poly.size() - 1) % poly.size()];
    const Eigen::Vector3d& b = poly[i];
    const bool ia = a.z() >= kNear, ib = b.z() >= kNear;
    if (ia != ib) out.push_back(a + (kNear - a.z()) / (b.z() - a.z()) * (b - a));
    if (ib) out.push_back(b);
  }
  return out;
}

}  // namespace

Status PaintCamera(const SampleToRender& sample, const CameraSpec& camera, const std::string& path,
                   int jpeg_quality) {
  const int W = camera.width, H = camera.height;
  cv::Mat img(H, W, CV_8UC3);
  // Camera -> global.
  const nuscenes::Pose cam_to_global = sample.ego.Then(camera.sensor_to_ego);
  const Eigen::Matrix3d r = cam_to_global.rotation.toRotationMatrix();
  const Eigen::Vector3d origin = cam_to_global.translation;
  const Eigen::Matrix3d kinv = camera.intrinsic.inverse();
  const cv::Vec3b sky = BgrPixel(HsvToRgb(210, 0.15, 0.85));
  for (int v = 0; v < H; ++v) {
    cv::Vec3b* row = img.ptr<cv::Vec3b>(v);
    const Eigen::Vector3d d0 = r * (kinv * Eigen::Vector3d(0.5, v + 0.5, 1));
    const Eigen::Vector3d du = r * kinv.col(0);
    for (int u = 0; u < W; ++u) {
      const Eigen::Vector3d d = d0 + u * du;
      if (d.z() < -1e-6) {
        const double t = -origin.z() / d.z();
        if (t < 400) {
          row[u] = GroundColor(origin.x() + t * d.x(), origin.y() + t * d.y());
          continue;
        }
      }
      row[u] = sky;
    }
  }
  // Boxes in the camera frame, far to near.
  struct Item {
    Box3D box;
    const PlacedBox* placed;
  };
  std::vector<Item> items;
  for (const PlacedBox& p : sample.boxes) {
    Box3D cam = nuscenes::ToFrame(nuscenes::ToFrame(p.box, sample.ego), camera.sensor_to_ego);
    if (cam.center.z() + cam.size.norm() < kNear) continue;
    items.push_back({cam, &p});
  }
  std::sort(items.begin(), items.end(),
            [](const Item& a, const Item& b) { return a.box.center.norm() > b.box.center.norm(); });
  // Faces by devkit corner index, with the shade of each (top brightest).
  static const int kFaces[6][4] = {{0, 1, 2, 3}, {4, 5, 6, 7}, {0, 1, 5, 4},
                                   {2, 3, 7, 6}, {0, 3, 7, 4}, {1, 2, 6, 5}};
  static const double kShade[6] = {0.78, 0.62, kMaxShade, kMinShade, 0.70, 0.52};
  for (const Item& it : items) {
    const auto c = nuscenes::BoxCorners(it.box);
    struct Face {
      int index;
      double dist;
    };
    std::vector<Face> faces;
    for (int f = 0; f < 6; ++f) {
      Eigen::Vector3d center = Eigen::Vector3d::Zero();
      for (int k : kFaces[f]) center += c[k] / 4;
      // Outward normal from the box centre; visible when it faces the camera (at the origin).
      const Eigen::Vector3d n = center - it.box.center;
      if (n.dot(center) >= 0) continue;
      faces.push_back({f, center.norm()});
    }
    std::sort(faces.begin(), faces.end(),
              [](const Face& a, const Face& b) { return a.dist > b.dist; });
    for (const Face& f : faces) {
      std::vector<Eigen::Vector3d> poly;
      for (int k : kFaces[f.index]) poly.push_back(c[k]);
      poly = ClipNear(poly);
      if (poly.size() < 3) continue;
      std::vector<cv::Point> pts;
      for (const Eigen::Vector3d& p : poly) {
        Eigen::Vector2d uv = nuscenes::Project(camera.intrinsic, p);
        uv = uv.cwiseMax(-1e5).cwiseMin(1e5);
        pts.emplace_back(static_cast<int>(std::lround(uv.x() * 16)),
                         static_cast<int>(std::lround(uv.y() * 16)));
      }
      const double shade = kShade[f.index];
      std::array<uint8_t, 3> rgb = it.placed->cls ? ClassColor(*it.placed->cls, shade)
                                                  : HsvToRgb(0, 0, shade * 0.8);  // grey
      cv::fillConvexPoly(img, pts, cv::Scalar(rgb[2], rgb[1], rgb[0]), cv::LINE_8, 4);
    }
  }
  std::vector<uchar> jpeg;
  if (!cv::imencode(".jpg", img, jpeg, {cv::IMWRITE_JPEG_QUALITY, jpeg_quality})) {
    return Status::Internal("cannot encode " + path);
  }
  std::error_code ec;
  std::filesystem::create_directories(std::filesystem::path(path).parent_path(), ec);
  FILE* f = std::fopen(path.c_str(), "wb");
  if (f == nullptr) return Status::Internal("cannot write " + path);
  bool ok = std::fwrite(jpeg.data(), 1, jpeg.size(), f) == jpeg.size();
  ok = std::fclose(f) == 0 && ok;
  return ok ? Status::Ok() : Status::Internal("cannot write " + path);
}

}  // namespace visa::sim

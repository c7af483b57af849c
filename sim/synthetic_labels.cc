#include "sim/synthetic_labels.h"

#include <algorithm>
#include <cmath>
#include <filesystem>

#include "sim/npy_writer.h"
#include "sim/nuscenes_tables.h"

namespace visa::sim {
namespace {

int64_t Flat(const LabelGrid& g, int i, int j, int k) {
  return (static_cast<int64_t>(i) * g.ny + j) * g.nz + k;
}

}  // namespace

LabelGrid Occ3dLabelGrid() { return {{-40, -40, -1}, {0.4, 0.4, 0.4}}; }
LabelGrid SurroundOccLabelGrid() { return {{-50, -50, -5}, {0.5, 0.5, 0.5}}; }

std::vector<uint8_t> LabelVoxels(const SampleToRender& s, const LabelGrid& g,
                                 const nuscenes::Pose& frame_to_global) {
  std::vector<uint8_t> out(static_cast<size_t>(g.nx) * g.ny * g.nz, 17);
  const Eigen::Matrix3d r = frame_to_global.rotation.toRotationMatrix();
  // Stuff: the flat world only depends on global (x, y) and the voxel's global height.
  for (int i = 0; i < g.nx; ++i) {
    for (int j = 0; j < g.ny; ++j) {
      for (int k = 0; k < g.nz; ++k) {
        Eigen::Vector3d c =
            (Eigen::Vector3d(i, j, k).array() + 0.5).matrix().cwiseProduct(g.voxel) + g.min;
        Eigen::Vector3d p = r * c + frame_to_global.translation;
        out[Flat(g, i, j, k)] = static_cast<uint8_t>(StuffLabel(p.x(), p.y(), p.z(), g.voxel.z()));
      }
    }
  }
  // Objects: visit the voxels of each box's bounding range in the grid frame.
  for (const PlacedBox& pb : s.boxes) {
    const nuscenes::Box3D local = nuscenes::ToFrame(pb.box, frame_to_global);
    const uint8_t label = pb.cls ? static_cast<uint8_t>(OccupancyLabel(*pb.cls)) : 0;
    Eigen::Vector3d lo = local.center, hi = local.center;
    for (const Eigen::Vector3d& c : nuscenes::BoxCorners(local)) {
      lo = lo.cwiseMin(c);
      hi = hi.cwiseMax(c);
    }
    Eigen::Vector3i a = ((lo - g.min).cwiseQuotient(g.voxel)).array().floor().cast<int>();
    Eigen::Vector3i b = ((hi - g.min).cwiseQuotient(g.voxel)).array().floor().cast<int>();
    a = a.cwiseMax(Eigen::Vector3i::Zero());
    b = b.cwiseMin(Eigen::Vector3i(g.nx - 1, g.ny - 1, g.nz - 1));
    bool any = false;
    for (int i = a.x(); i <= b.x(); ++i) {
      for (int j = a.y(); j <= b.y(); ++j) {
        for (int k = a.z(); k <= b.z(); ++k) {
          Eigen::Vector3d c =
              (Eigen::Vector3d(i, j, k).array() + 0.5).matrix().cwiseProduct(g.voxel) + g.min;
          if (nuscenes::PointInBox(local, c)) {
            out[Flat(g, i, j, k)] = label;
            any = true;
          }
        }
      }
    }
    if (!any) {
      Eigen::Vector3i v =
          ((local.center - g.min).cwiseQuotient(g.voxel)).array().floor().cast<int>();
      if ((v.array() >= 0).all() && v.x() < g.nx && v.y() < g.ny && v.z() < g.nz) {
        out[Flat(g, v.x(), v.y(), v.z())] = label;
      }
    }
  }
  return out;
}

Status WriteOccupancyLabels(const SampleToRender& s, const nuscenes::Pose& lidar_to_ego,
                            const std::string& out_dir) {
  // Occ3D, ego frame.
  const LabelGrid g = Occ3dLabelGrid();
  std::vector<uint8_t> sem = LabelVoxels(s, g, s.ego);
  std::vector<uint8_t> mask_lidar(sem.size(), 0), mask_camera(sem.size(), 0);
  const std::vector<CameraSpec> rig = RealCameraRig();
  for (int i = 0; i < g.nx; ++i) {
    for (int j = 0; j < g.ny; ++j) {
      for (int k = 0; k < g.nz; ++k) {
        Eigen::Vector3d c =
            (Eigen::Vector3d(i, j, k).array() + 0.5).matrix().cwiseProduct(g.voxel) + g.min;
        const int64_t f = Flat(g, i, j, k);
        mask_lidar[f] = c.head<2>().norm() <= 40 ? 1 : 0;
        for (const CameraSpec& cam : rig) {
          Eigen::Vector3d p = cam.sensor_to_ego.ToChild(c);
          if (p.z() <= 0.1) continue;
          Eigen::Vector2d uv = nuscenes::Project(cam.intrinsic, p);
          if (uv.x() >= 0 && uv.x() < cam.width && uv.y() >= 0 && uv.y() < cam.height) {
            mask_camera[f] = 1;
            break;
          }
        }
      }
    }
  }
  const std::vector<int64_t> shape = {g.nx, g.ny, g.nz};
  VISA_RETURN_IF_ERROR(
      WriteNpz(out_dir + "/gts/" + s.scene_name + "/" + s.sample_token + "/labels.npz",
               {{"semantics", NpyBytes("|u1", shape, sem.data(), sem.size())},
                {"mask_lidar", NpyBytes("|u1", shape, mask_lidar.data(), mask_lidar.size())},
                {"mask_camera", NpyBytes("|u1", shape, mask_camera.data(), mask_camera.size())}}));
  // SurroundOcc, LIDAR_TOP frame, sparse.
  const LabelGrid sg = SurroundOccLabelGrid();
  std::vector<uint8_t> dense = LabelVoxels(s, sg, s.ego.Then(lidar_to_ego));
  std::vector<int64_t> rows;
  for (int i = 0; i < sg.nx; ++i) {
    for (int j = 0; j < sg.ny; ++j) {
      for (int k = 0; k < sg.nz; ++k) {
        const uint8_t l = dense[Flat(sg, i, j, k)];
        if (l == 17) continue;
        rows.insert(rows.end(), {i, j, k, l});
      }
    }
  }
  const std::string base = std::filesystem::path(s.filenames.back()).filename().string();
  return WriteFile(out_dir + "/nuscenes_occ/samples/" + base + ".npy",
                   NpyBytes("<i8", {static_cast<int64_t>(rows.size() / 4), 4}, rows.data(),
                            rows.size() * sizeof(int64_t)));
}

}  // namespace visa::sim

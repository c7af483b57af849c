// Writes nuScenes v1.0 tables (the JSON files of <dataroot>/<version>/) for tests and for the
// synthetic dataset generator: tokens are made consistent (prev/next chains, first/last
// tokens, nbr_* counts) when the tables are written.
//
//   TablesBuilder b(/*seed=*/7);
//   b.SetRig(RealCameraRig());                         // six cameras + LIDAR_TOP
//   std::string scene = b.AddScene("scene-0001");
//   std::string s = b.AddSample(scene, 1531883530447423, ego_to_global);
//   std::string inst = b.AddInstance("vehicle.car");
//   b.AddAnnotation(s, inst, box, /*lidar_pts=*/40, "4");
//   Status st = b.Write(dataroot, "v1.0-trainval");
//
// Memory: a few hundred bytes a row; the files are written with plain stdio, streaming.
// Errors: Write returns INTERNAL naming the file it could not write. Not thread safe.
#ifndef VISA_SIM_NUSCENES_TABLES_H_
#define VISA_SIM_NUSCENES_TABLES_H_

#include <Eigen/Core>
#include <cstdint>
#include <string>
#include <unordered_map>
#include <vector>

#include "core/status.h"
#include "nuscenes/geometry.h"

namespace visa::sim {

struct CameraSpec {
  std::string channel;  // "CAM_FRONT", ...
  Eigen::Matrix3d intrinsic = Eigen::Matrix3d::Identity();
  nuscenes::Pose sensor_to_ego;
  int width = 1600, height = 900;
};

// The six cameras with the real calibration of log n015-2018-07-18 (intrinsics and extrinsics
// from tests/data/nuscenes_mono3d_sample), in devkit channel order.
std::vector<CameraSpec> RealCameraRig();
// LIDAR_TOP of the same log (sensor -> ego).
nuscenes::Pose RealLidarPose();

class TablesBuilder {
 public:
  explicit TablesBuilder(uint64_t seed);

  // A deterministic fresh token (32 hex digits).
  std::string NewToken();
  // The sensors of every sample; call once before AddSample.
  void SetRig(const std::vector<CameraSpec>& cameras, const nuscenes::Pose& lidar_to_ego);
  std::string AddScene(const std::string& name);
  // A key-frame sample with one sample_data per camera and LIDAR_TOP, all at `ego_to_global`.
  std::string AddSample(const std::string& scene, int64_t timestamp_us,
                        const nuscenes::Pose& ego_to_global);
  std::string AddInstance(const std::string& category_name);
  std::string AddAnnotation(const std::string& sample, const std::string& instance,
                            const nuscenes::Box3D& global_box, int lidar_pts,
                            const std::string& visibility_token);

  // The sample_data filename of a sample's channel ("samples/CAM_FRONT/<...>.jpg").
  const std::string& Filename(const std::string& sample, int channel_index) const;
  // Replaces it (e.g. to point at a real image). channel_index 6 is LIDAR_TOP.
  void SetFilename(const std::string& sample, int channel_index, const std::string& filename);
  int64_t SampleTimestamp(const std::string& sample) const;

  Status Write(const std::string& dataroot, const std::string& version) const;

 private:
  struct SampleRow {
    std::string token, scene;
    int64_t timestamp;
    nuscenes::Pose ego;
    std::vector<std::string> data_tokens, ego_tokens, filenames;  // per channel
  };
  struct AnnRow {
    std::string token, sample, instance, visibility;
    nuscenes::Box3D box;
    int lidar_pts;
  };
  uint64_t state_;
  std::vector<CameraSpec> cameras_;
  nuscenes::Pose lidar_;
  std::vector<std::string> sensor_tokens_, calib_tokens_;
  std::vector<std::pair<std::string, std::string>> scenes_;  // token, name
  std::string log_token_;
  std::vector<SampleRow> samples_;
  std::unordered_map<std::string, size_t> sample_index_;
  std::vector<std::pair<std::string, std::string>> instances_;  // token, category name
  std::vector<AnnRow> anns_;
};

}  // namespace visa::sim

#endif  // VISA_SIM_NUSCENES_TABLES_H_

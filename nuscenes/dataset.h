// An in-memory nuScenes v1.0 dataset: the nuScenes v1.0 tables (as the devkit
// reads them), cross-linked by index, read with a streaming parser so that the full trainval
// tables fit in a few hundred MB (see reader.h for loading).
//
//   std::unique_ptr<Dataset> ds = *LoadDataset({root, "v1.0-mini"});
//   for (const Scene& scene : ds->scenes())
//     for (int s : scene.samples)                       // in time order: frame index = position
//       for (int a : ds->sample(s).annotations) {       // in table order: box index = position
//         Box3D global = ds->AnnotationBox(a);
//         Box3D ego = ds->BoxInEgo(a, ds->sample(s).lidar);   // LIDAR_TOP's ego pose
//       }
//
// Kept: every scene, sample, instance, category, sensor and calibrated sensor of the kept
// scenes; only the key-frame sample_data of the six cameras and LIDAR_TOP, and only the ego
// poses they use. Indices are int32 into the vectors below; -1 means none.
// Thread safety: immutable after loading; safe to read from many threads.
#ifndef VISA_NUSCENES_DATASET_H_
#define VISA_NUSCENES_DATASET_H_

#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <unordered_map>
#include <vector>

#include "core/taxonomy.h"
#include "nuscenes/geometry.h"
#include "nuscenes/token.h"

namespace visa::nuscenes {

// The six cameras in devkit order, then LIDAR_TOP.
enum class Channel : uint8_t {
  kCamFrontLeft = 0,
  kCamFront,
  kCamFrontRight,
  kCamBackLeft,
  kCamBack,
  kCamBackRight,
  kLidarTop,
};
inline constexpr int kNumCameras = 6;
std::string_view ChannelName(Channel c);  // "CAM_FRONT_LEFT", ..., "LIDAR_TOP"
std::optional<Channel> ChannelFromName(std::string_view name);
inline Channel CameraAt(int i) { return static_cast<Channel>(i); }

// The object class of a nuScenes category name (devkit category_to_detection_name), or
// nullopt for the categories that are not audited.
std::optional<ObjectClass> ClassOfCategory(std::string_view category_name);

struct Category {
  Token token;
  std::string name;
  std::optional<ObjectClass> object_class;
};

struct Sensor {
  Token token;
  std::string channel;   // "CAM_FRONT", ...
  std::string modality;  // "camera", "lidar", "radar"
};

struct CalibratedSensor {
  Token token;
  int sensor = -1;
  Pose sensor_to_ego;
  Eigen::Matrix3d intrinsic = Eigen::Matrix3d::Zero();  // zero for non-cameras
};

struct EgoPose {
  Token token;
  Pose ego_to_global;
  int64_t timestamp = 0;
};

struct SampleData {
  Token token;
  int sample = -1;
  int ego_pose = -1;
  int calibrated_sensor = -1;
  Channel channel = Channel::kCamFront;
  std::string filename;  // relative to the dataroot
  int width = 0, height = 0;
  int64_t timestamp = 0;
};

struct Scene {
  Token token;
  std::string name;
  Token log_token;
  int nbr_samples = 0;
  std::vector<int> samples;  // in time order; a sample's frame index is its position here
};

struct Sample {
  Token token;
  int64_t timestamp = 0;
  int scene = -1;
  int frame_index = -1;
  std::array<int, kNumCameras> cameras{-1, -1, -1, -1, -1, -1};  // key-frame sample_data
  int lidar = -1;                                                // LIDAR_TOP key frame
  std::vector<int> annotations;  // in table order; a box's box index is its position here
};

struct Instance {
  Token token;
  // The instance's audit key when it is not its token's hex: a tracked object's
  // ("track-<scene token>-<tracking id>", tracks/tracked_dataset.h), which cannot collide with
  // an annotation's key (32 hex digits, or scene/frame/box).
  std::string key;
  int category = -1;
  int nbr_annotations = 0;
  std::vector<int> annotations;  // the track, in time order
};

struct Annotation {
  Token token;
  int sample = -1;
  int instance = -1;
  int prev = -1, next = -1;
  int box_index = -1;                                     // position in its sample's annotations
  Eigen::Vector3d translation = Eigen::Vector3d::Zero();  // global, metres
  Eigen::Vector3d size = Eigen::Vector3d::Ones();         // w, l, h
  Eigen::Quaterniond rotation = Eigen::Quaterniond::Identity();
  int num_lidar_pts = 0;
  int num_radar_pts = 0;
  uint8_t visibility = 0;  // 1..4 ("1".."4"), 0 when not annotated
};

class Dataset {
 public:
  Dataset() = default;
  Dataset(const Dataset&) = delete;
  Dataset& operator=(const Dataset&) = delete;

  const std::string& dataroot() const { return dataroot_; }
  const std::string& version() const { return version_; }

  const std::vector<Scene>& scenes() const { return scenes_; }
  const std::vector<Sample>& samples() const { return samples_; }
  const std::vector<SampleData>& sample_data() const { return sample_data_; }
  const std::vector<Annotation>& annotations() const { return annotations_; }
  const std::vector<Instance>& instances() const { return instances_; }
  const std::vector<Category>& categories() const { return categories_; }
  const std::vector<CalibratedSensor>& calibrated_sensors() const { return calibrated_; }
  const std::vector<Sensor>& sensors() const { return sensors_; }
  const std::vector<EgoPose>& ego_poses() const { return ego_poses_; }

  const Scene& scene(int i) const { return scenes_[i]; }
  const Sample& sample(int i) const { return samples_[i]; }
  const SampleData& data(int i) const { return sample_data_[i]; }
  const Annotation& annotation(int i) const { return annotations_[i]; }
  const Instance& instance(int i) const { return instances_[i]; }

  // Index of a token, or -1.
  int FindScene(const Token& t) const;
  int FindSceneByName(std::string_view name) const;
  int FindSample(const Token& t) const;
  int FindAnnotation(const Token& t) const;
  int FindInstance(const Token& t) const;

  // The category (and object class) of an annotation.
  const Category& CategoryOf(int annotation) const;
  // The audit key (and crop record instance_token) of an instance: its key, else its token.
  std::string InstanceKey(int instance) const;

  // This dataset (scenes, samples, sensors, poses) with other boxes in place of its
  // annotations: a tracker's boxes go through view selection, extraction and grounding as
  // annotations do. Each annotation names its sample and instance (indices into this dataset's
  // samples and `instances`), in the order its sample lists them; box_index, prev/next, each
  // sample's and instance's lists and the token indices are rebuilt here. Instances without a
  // valid category, or annotations out of range, are the caller's bug (checked by assert).
  std::unique_ptr<Dataset> WithBoxes(std::vector<Category> categories,
                                     std::vector<Instance> instances,
                                     std::vector<Annotation> annotations) const;
  // The annotation as a global box.
  Box3D AnnotationBox(int annotation) const;
  // The annotation's box in the ego frame at the time of `sample_data` (its ego pose), and in
  // that sensor's frame (e.g. LIDAR_TOP for SurroundOcc, a camera for projection).
  Box3D BoxInEgo(int annotation, int sample_data) const;
  Box3D BoxInSensor(int annotation, int sample_data) const;
  // A global box in a sample_data's sensor frame (global -> ego -> sensor).
  Box3D GlobalToSensor(const Box3D& global, int sample_data) const;
  const Pose& EgoPoseOf(int sample_data) const;
  const CalibratedSensor& CalibrationOf(int sample_data) const;

 private:
  friend class DatasetBuilder;

  std::string dataroot_, version_;
  std::vector<Scene> scenes_;
  std::vector<Sample> samples_;
  std::vector<SampleData> sample_data_;
  std::vector<Annotation> annotations_;
  std::vector<Instance> instances_;
  std::vector<Category> categories_;
  std::vector<CalibratedSensor> calibrated_;
  std::vector<Sensor> sensors_;
  std::vector<EgoPose> ego_poses_;
  std::unordered_map<Token, int, TokenHash> scene_index_, sample_index_, annotation_index_,
      instance_index_;
};

}  // namespace visa::nuscenes

#endif  // VISA_NUSCENES_DATASET_H_

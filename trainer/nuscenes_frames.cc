#include "trainer/nuscenes_frames.h"

#include <string>

namespace visa::trainer {

StatusOr<Frame> FrameFromSample(const nuscenes::Dataset& ds, int sample, OccupancyFrame frame) {
  if (sample < 0 || sample >= static_cast<int>(ds.samples().size())) {
    return Status::InvalidArgument("sample index " + std::to_string(sample) + " out of range");
  }
  const nuscenes::Sample& s = ds.sample(sample);
  if (s.lidar < 0) {
    return Status::InvalidArgument("sample " + s.token.Hex() + " has no LIDAR_TOP key frame");
  }
  Frame f;
  f.scene_token = ds.scene(s.scene).token.Hex();
  f.sample_token = s.token.Hex();
  f.frame_index = s.frame_index;
  for (size_t pos = 0; pos < s.annotations.size(); ++pos) {
    const int a = s.annotations[pos];
    const std::optional<ObjectClass>& cls = ds.CategoryOf(a).object_class;
    if (!cls) continue;
    const nuscenes::Annotation& ann = ds.annotation(a);
    nuscenes::Box3D b =
        frame == OccupancyFrame::kEgo ? ds.BoxInEgo(a, s.lidar) : ds.BoxInSensor(a, s.lidar);
    FrameBox fb;
    fb.instance_token = ann.instance >= 0 ? ds.InstanceKey(ann.instance) : "";
    fb.box_index = static_cast<int>(pos);
    fb.cls = *cls;
    fb.box = OrientedBox{b.center, b.size, b.orientation};
    f.boxes.push_back(std::move(fb));
  }
  return f;
}

StatusOr<nuscenes::Pose> GridPoseAt(const nuscenes::Dataset& ds, int sample, OccupancyFrame frame) {
  if (sample < 0 || sample >= static_cast<int>(ds.samples().size())) {
    return Status::InvalidArgument("sample index " + std::to_string(sample) + " out of range");
  }
  const nuscenes::Sample& s = ds.sample(sample);
  if (s.lidar < 0) {
    return Status::InvalidArgument("sample " + s.token.Hex() + " has no LIDAR_TOP key frame");
  }
  const nuscenes::Pose& ego = ds.EgoPoseOf(s.lidar);
  if (frame == OccupancyFrame::kEgo) return ego;
  return ego.Then(ds.CalibrationOf(s.lidar).sensor_to_ego);
}

RigidTransform TargetToSource(const nuscenes::Pose& target_to_global,
                              const nuscenes::Pose& source_to_global) {
  const Eigen::Matrix3d rs_t = source_to_global.rotation.conjugate().toRotationMatrix();
  RigidTransform t;
  t.rotation = rs_t * target_to_global.rotation.toRotationMatrix();
  t.translation = rs_t * (target_to_global.translation - source_to_global.translation);
  return t;
}

int SampleAfter(const nuscenes::Dataset& ds, int sample, int k) {
  if (sample < 0 || sample >= static_cast<int>(ds.samples().size()) || k < 0) return -1;
  const nuscenes::Sample& s = ds.sample(sample);
  const std::vector<int>& order = ds.scene(s.scene).samples;
  const size_t at = static_cast<size_t>(s.frame_index) + static_cast<size_t>(k);
  return at < order.size() ? order[at] : -1;
}

}  // namespace visa::trainer

#include "trainer/nuscenes_frames.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>

#include "nuscenes/reader.h"
#include "sim/nuscenes_tables.h"
#include "trainer/grounding.h"

namespace visa::trainer {
namespace {

nuscenes::Box3D Upright(double x, double y, double w, double l, double h, double yaw) {
  nuscenes::Box3D b;
  b.center = {x, y, h / 2};
  b.size = {w, l, h};
  b.orientation = Eigen::Quaterniond(Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()));
  return b;
}

TEST(NuscenesFramesTest, BoxesInTheEgoAndLidarFramesOfTheSample) {
  std::string root =
      (std::filesystem::temp_directory_path() / ("visa_nusc_frames_" + std::to_string(getpid())))
          .string();
  std::filesystem::remove_all(root);
  sim::TablesBuilder b(3);
  b.SetRig(sim::RealCameraRig(), sim::RealLidarPose());
  std::string scene = b.AddScene("scene-0001");
  // The ego at (100, 200) heading 90 degrees (facing global +y).
  nuscenes::Pose ego;
  ego.translation = {100, 200, 0};
  ego.rotation = Eigen::Quaterniond(Eigen::AngleAxisd(M_PI / 2, Eigen::Vector3d::UnitZ()));
  std::string s0 = b.AddSample(scene, 1000000, ego);
  std::string bus = b.AddInstance("vehicle.bus.rigid");
  std::string dog = b.AddInstance("animal");
  std::string car = b.AddInstance("vehicle.car");
  // 10 m ahead of the ego (global +y), heading along the ego's heading.
  b.AddAnnotation(s0, bus, Upright(100, 210, 2.9, 11, 3.4, M_PI / 2), 100, "4");
  b.AddAnnotation(s0, dog, Upright(95, 200, 0.3, 0.8, 0.5, 0), 5, "4");
  // 5 m to the ego's right (global +x), heading global +x.
  b.AddAnnotation(s0, car, Upright(105, 200, 1.9, 4.6, 1.7, 0), 50, "4");
  ASSERT_TRUE(b.Write(root, "v1.0-mini").ok());
  auto ds = nuscenes::LoadDataset({root, "v1.0-mini"});
  ASSERT_TRUE(ds.ok()) << ds.status().ToString();

  StatusOr<Frame> f = FrameFromSample(**ds, 0, OccupancyFrame::kEgo);
  ASSERT_TRUE(f.ok()) << f.status().ToString();
  ASSERT_EQ(f->boxes.size(), 2u);  // the animal has no object class
  EXPECT_EQ(f->frame_index, 0);
  EXPECT_EQ(f->sample_token.size(), 32u);
  const FrameBox& fb = f->boxes[0];
  EXPECT_EQ(fb.cls, ObjectClass::kBus);
  EXPECT_EQ(fb.box_index, 0);
  EXPECT_EQ(fb.instance_token, bus);
  EXPECT_TRUE(fb.box.center.isApprox(Eigen::Vector3d(10, 0, 1.7), 1e-9)) << fb.box.center;
  // Heading along the ego's x axis: its length runs along x.
  EXPECT_TRUE(fb.box.Contains({15, 0, 1}));
  EXPECT_FALSE(fb.box.Contains({10, 3, 1}));
  const FrameBox& cb = f->boxes[1];
  EXPECT_EQ(cb.box_index, 2);  // position in the sample, the animal counted
  EXPECT_TRUE(cb.box.center.isApprox(Eigen::Vector3d(0, -5, 0.85), 1e-9)) << cb.box.center;

  // LIDAR_TOP frame: the same boxes relative to the lidar's mounting.
  StatusOr<Frame> lf = FrameFromSample(**ds, 0, OccupancyFrame::kLidarTop);
  ASSERT_TRUE(lf.ok());
  nuscenes::Pose lidar = sim::RealLidarPose();
  EXPECT_TRUE(lf->boxes[0].box.center.isApprox(lidar.ToChild(fb.box.center), 1e-9));
  EXPECT_EQ(FrameFromSample(**ds, 5, OccupancyFrame::kEgo).status().code(),
            StatusCode::kInvalidArgument);
  std::filesystem::remove_all(root);
}

}  // namespace
}  // namespace visa::trainer

#include "app/train_demo.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <sstream>

#include "nuscenes/reader.h"
#include "sim/nuscenes_tables.h"
#include "trainer/grounding.h"
#include "trainer/npy.h"
#include "trainer/nuscenes_frames.h"
#include "trainer/occupancy_labels.h"

namespace visa::app {
namespace {

nuscenes::Box3D Upright(double x, double y, double w, double l, double h) {
  nuscenes::Box3D b;
  b.center = {x, y, h / 2};
  b.size = {w, l, h};
  return b;
}

// Two scenes of three samples: tables, and Occ3D labels painted from the boxes.
std::string MakeDataset() {
  std::string root =
      (std::filesystem::temp_directory_path() / ("visa_demo_test_" + std::to_string(getpid())))
          .string();
  std::filesystem::remove_all(root);
  sim::TablesBuilder b(5);
  b.SetRig(sim::RealCameraRig(), sim::RealLidarPose());
  const char* cats[] = {"vehicle.car",
                        "vehicle.bus.rigid",
                        "vehicle.truck",
                        "human.pedestrian.adult",
                        "movable_object.trafficcone",
                        "vehicle.bicycle"};
  for (int sc = 0; sc < 2; ++sc) {
    std::string scene = b.AddScene(sc == 0 ? "scene-0001" : "scene-0002");
    std::vector<std::string> inst;
    for (const char* c : cats) inst.push_back(b.AddInstance(c));
    for (int t = 0; t < 3; ++t) {
      nuscenes::Pose ego;
      ego.translation = {2.0 * t, 0, 0};
      std::string s = b.AddSample(scene, 1000000 + 500000 * t + sc * 100000000LL, ego);
      b.AddAnnotation(s, inst[0], Upright(8, 3, 1.9, 4.6, 1.7), 50, "4");
      b.AddAnnotation(s, inst[1], Upright(15, -5, 2.9, 11, 3.4), 80, "4");
      b.AddAnnotation(s, inst[2], Upright(-10, 6, 2.5, 7, 3), 60, "4");
      b.AddAnnotation(s, inst[3], Upright(5, -2, 0.7, 0.7, 1.8), 20, "3");
      b.AddAnnotation(s, inst[4], Upright(3, 4, 0.5, 0.5, 1.0), 10, "3");
      b.AddAnnotation(s, inst[5], Upright(-4, -4, 0.6, 1.8, 1.2), 10, "3");
    }
  }
  EXPECT_TRUE(b.Write(root, "v1.0-mini").ok());
  auto ds = nuscenes::LoadDataset({root, "v1.0-mini"});
  EXPECT_TRUE(ds.ok());
  const trainer::GridSpec& g = trainer::Occ3dGrid();
  for (size_t s = 0; s < (*ds)->samples().size(); ++s) {
    trainer::Frame f = *trainer::FrameFromSample(**ds, static_cast<int>(s), g.frame);
    std::string sem(g.VoxelCount(), static_cast<char>(kOccupancyFree));
    for (int i = 0; i < 200; ++i)
      for (int j = 0; j < 200; ++j) sem[g.Flat(i, j, 2)] = 11;  // road at z = 0
    for (const trainer::FrameBox& fb : f.boxes) {
      for (int i = 0; i < 200; ++i)
        for (int j = 0; j < 200; ++j)
          for (int k = 3; k < 16; ++k)
            if (fb.box.Contains(g.VoxelCenter(i, j, k)))
              sem[g.Flat(i, j, k)] = OccupancyLabel(fb.cls);
    }
    std::string mask(g.VoxelCount(), '\x01');
    const nuscenes::Sample& smp = (*ds)->sample(static_cast<int>(s));
    std::string dir = root + "/gts/" + (*ds)->scene(smp.scene).name + "/" + smp.token.Hex();
    std::filesystem::create_directories(dir);
    EXPECT_TRUE(
        trainer::WriteNpz(dir + "/labels.npz", {{"semantics", trainer::EncodeNpy("|u1", {200, 200, 16}, sem)},
                                       {"mask_lidar", trainer::EncodeNpy("|u1", {200, 200, 16}, mask)},
                                       {"mask_camera", trainer::EncodeNpy("|u1", {200, 200, 16}, mask)}})
            .ok());
  }
  return root;
}

TEST(TrainDemoTest, TrainsBothHeadsAndEvaluates) {
  DemoOptions o;
  o.dataroot = MakeDataset();
  o.version = "v1.0-mini";
  o.epochs = 3;
  o.free_voxels_per_frame = 4000;
  std::ostringstream log;
  StatusOr<DemoReport> r = RunTrainDemo(o, log);
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  EXPECT_EQ(r->train_frames, 3);
  EXPECT_EQ(r->val_frames, 3);
  EXPECT_EQ(r->audits, 12);  // 6 instances per scene
  ASSERT_EQ(r->baseline.occ_loss.size(), 3u);
  EXPECT_LT(r->baseline.occ_loss.back(), r->baseline.occ_loss.front());  // it learns
  EXPECT_LT(r->visa.occ_loss.back(), r->visa.occ_loss.front());
  EXPECT_GT(r->visa.visa_loss.front(), 0);
  EXPECT_EQ(r->baseline.visa_loss.front(), 0);
  EXPECT_GT(r->baseline.metrics.all.miou, 0);
  EXPECT_GT(r->visa.metrics.all.voxels, 0);
  EXPECT_NE(log.str().find("head + VISA"), std::string::npos);
  EXPECT_NE(log.str().find("simulated"), std::string::npos);
  std::filesystem::remove_all(o.dataroot);
}

TEST(TrainDemoTest, NamesAMissingDataset) {
  DemoOptions o;
  o.dataroot = "/nonexistent/visa";
  std::ostringstream log;
  EXPECT_FALSE(RunTrainDemo(o, log).ok());
}

}  // namespace
}  // namespace visa::app

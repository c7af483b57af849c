// The real nuScenes sample of tests/data/nuscenes_mono3d_sample (see tests/data/README.md):
// nuScenes tables are built from its camera-frame boxes, and the reader + geometry must reproduce
// every devkit 2D box within 8 px; the CAM_BACK_LEFT crops must come out of the real image.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <set>

#include "core/record_json.h"
#include "core/shard.h"
#include "core/view_key.h"
#include "extract/crop_extractor.h"
#include "nuscenes/reader.h"
#include "nuscenes/selection.h"
#include "sim/nuscenes_tables.h"
#include "tests/tooling/subprocess.h"
#include "tests/tooling/test_data.h"

namespace visa::extract {
namespace {

using nuscenes::Box3D;
using nuscenes::Pose;

std::string SampleDir() {
  return std::filesystem::absolute(visa::testing::TestDataPath("nuscenes_mono3d_sample")).string();
}

Eigen::Quaterniond Quat(const nlohmann::json& q) {
  return Eigen::Quaterniond(q[0].get<double>(), q[1].get<double>(), q[2].get<double>(),
                            q[3].get<double>())
      .normalized();
}
Eigen::Vector3d Vec(const nlohmann::json& v) {
  return {v[0].get<double>(), v[1].get<double>(), v[2].get<double>()};
}

const char* CategoryOf(const std::string& cls) {
  static const std::map<std::string, const char*> m = {
      {"car", "vehicle.car"},
      {"truck", "vehicle.truck"},
      {"trailer", "vehicle.trailer"},
      {"bus", "vehicle.bus.rigid"},
      {"construction_vehicle", "vehicle.construction"},
      {"bicycle", "vehicle.bicycle"},
      {"motorcycle", "vehicle.motorcycle"},
      {"pedestrian", "human.pedestrian.adult"},
      {"traffic_cone", "movable_object.trafficcone"},
      {"barrier", "movable_object.barrier"}};
  return m.at(cls);
}

struct RealSample {
  std::string root;
  nlohmann::json coco;
  std::map<std::string, int> channel_of_image;  // image id -> channel index
  std::vector<int> box_of_annotation;           // coco annotation -> box index in the sample
};

// The README's convention: length along local x, width along local z, height along y (down),
// rotated about the camera y axis by -rot.
Box3D CameraBox(const nlohmann::json& b) {
  Box3D box;
  box.center = {b[0].get<double>(), b[1].get<double>(), b[2].get<double>()};
  box.size = {b[3].get<double>(), b[4].get<double>(), b[5].get<double>()};  // w, l, h
  Eigen::Matrix3d axes;  // box x (length) -> cam x, box y (width) -> cam z, box z (up) -> -cam y
  axes.col(0) = Eigen::Vector3d(1, 0, 0);
  axes.col(1) = Eigen::Vector3d(0, 0, 1);
  axes.col(2) = Eigen::Vector3d(0, -1, 0);
  box.orientation =
      Eigen::Quaterniond(Eigen::AngleAxisd(-b[6].get<double>(), Eigen::Vector3d::UnitY()) * axes);
  return box;
}

RealSample Build() {
  RealSample r;
  r.root = visa::testing::MakeTempDir("realsample");
  std::ifstream in(SampleDir() + "/nus_infos_mono3d.coco.json");
  EXPECT_TRUE(in.good()) << SampleDir();
  r.coco = nlohmann::json::parse(in);
  std::vector<sim::CameraSpec> rig = sim::RealCameraRig();
  Pose ego;
  std::map<std::string, std::string> file_of_channel;
  for (const auto& im : r.coco["images"]) {
    const std::string file = im["file_name"];
    const std::string channel = file.substr(8, file.find('/', 8) - 8);
    for (size_t c = 0; c < rig.size(); ++c) {
      if (rig[c].channel != channel) continue;
      r.channel_of_image[im["id"]] = static_cast<int>(c);
      rig[c].sensor_to_ego = {Quat(im["cam2ego_rotation"]), Vec(im["cam2ego_translation"])};
      const auto& k = im["cam_intrinsic"];
      for (int i = 0; i < 3; ++i) {
        for (int j = 0; j < 3; ++j) rig[c].intrinsic(i, j) = k[i][j].get<double>();
      }
    }
    ego = {Quat(im["ego2global_rotation"]), Vec(im["ego2global_translation"])};
    file_of_channel[channel] = file;
  }
  EXPECT_EQ(r.channel_of_image.size(), 6u);
  sim::TablesBuilder b(1);
  b.SetRig(rig, sim::RealLidarPose());
  const std::string scene = b.AddScene("scene-0001");
  const std::string sample = b.AddSample(scene, 1531883530447423, ego);
  for (size_t c = 0; c < rig.size(); ++c) b.SetFilename(sample, c, file_of_channel[rig[c].channel]);
  // Global boxes; the same object seen by two cameras is one box.
  std::vector<std::pair<Box3D, std::string>> boxes;
  std::vector<std::string> image_of_box;
  for (const auto& a : r.coco["annotations"]) {
    const int c = r.channel_of_image.at(a["image_id"]);
    const Box3D g = nuscenes::FromFrame(
        nuscenes::FromFrame(CameraBox(a["bbox_cam3d"]), rig[c].sensor_to_ego), ego);
    int found = -1;
    for (size_t i = 0; i < boxes.size(); ++i) {
      if ((boxes[i].first.center - g.center).norm() < 1.0 &&
          boxes[i].second == a["category_name"] && image_of_box[i] != a["image_id"]) {
        found = static_cast<int>(i);
      }
    }
    if (found < 0) {
      found = static_cast<int>(boxes.size());
      boxes.emplace_back(g, a["category_name"]);
      image_of_box.push_back(a["image_id"]);
    }
    r.box_of_annotation.push_back(found);
  }
  for (const auto& [box, cls] : boxes) {
    b.AddAnnotation(sample, b.AddInstance(CategoryOf(cls)), box, 10, "4");
  }
  EXPECT_TRUE(b.Write(r.root, "v1.0-trainval").ok());
  std::filesystem::create_directory_symlink(SampleDir() + "/samples", r.root + "/samples");
  return r;
}

TEST(RealSample, EveryTightBoxMatchesTheDevkitBoxWithin8Px) {
  RealSample r = Build();
  auto ds = nuscenes::LoadDataset({r.root, "v1.0-trainval"});
  ASSERT_TRUE(ds.ok()) << ds.status().ToString();
  const nuscenes::Sample& s = (*ds)->sample(0);
  // 11 annotations; one truck is seen by CAM_FRONT and CAM_FRONT_LEFT.
  ASSERT_EQ(s.annotations.size(), 10u);
  const auto views = nuscenes::SampleViews(**ds, 0, nuscenes::ViewOptions());
  int checked = 0;
  for (size_t i = 0; i < r.coco["annotations"].size(); ++i) {
    const auto& a = r.coco["annotations"][i];
    const int cam = r.channel_of_image.at(a["image_id"]);
    const int ann = s.annotations[r.box_of_annotation[i]];
    const nuscenes::BoxView* v = nullptr;
    for (const auto& x : views) {
      if (x.annotation == ann && x.camera == cam) v = &x;
    }
    ASSERT_NE(v, nullptr) << "annotation " << i << " not seen by camera " << cam;
    const double x = a["bbox"][0], y = a["bbox"][1], w = a["bbox"][2], h = a["bbox"][3];
    EXPECT_NEAR(v->tight.x0, x, 8) << "annotation " << i;
    EXPECT_NEAR(v->tight.y0, y, 8) << "annotation " << i;
    EXPECT_NEAR(v->tight.x1, x + w, 8) << "annotation " << i;
    EXPECT_NEAR(v->tight.y1, y + h, 8) << "annotation " << i;
    ++checked;
  }
  EXPECT_EQ(checked, 11);
}

TEST(RealSample, BackLeftCropsComeOutOfTheRealImage) {
  RealSample r = Build();
  auto ds = nuscenes::LoadDataset({r.root, "v1.0-trainval"});
  ASSERT_TRUE(ds.ok()) << ds.status().ToString();
  std::vector<nuscenes::PlannedCrop> plan;
  for (const auto& p : nuscenes::PlanCrops(**ds, nuscenes::SelectOptions())) {
    if (p.record.camera == "CAM_BACK_LEFT") plan.push_back(p);
  }
  ASSERT_EQ(plan.size(), 5u);  // three traffic cones and two pedestrians
  ExtractOptions o;
  o.out = r.root + "/out";
  auto st = ExtractCrops(**ds, plan, o, nullptr);
  ASSERT_TRUE(st.ok()) << st.status().ToString();
  EXPECT_EQ(st->written, 5);
  EXPECT_EQ(st->images, 1);
  cv::Mat src = cv::imread(r.root + "/" + (*ds)->data(plan[0].sample_data).filename);
  ASSERT_FALSE(src.empty());
  auto manifest = ReadManifest(o.out + "/manifest.jsonl");
  ASSERT_TRUE(manifest.ok());
  ASSERT_EQ(manifest->size(), 5u);
  for (const CropRecord& c : *manifest) {
    const std::string bytes = visa::testing::ReadFile(o.out + "/" + c.image_path);
    EXPECT_EQ(c.image_hash, Hex64(Fnv1a64(bytes)));
    cv::Mat crop = cv::imread(o.out + "/" + c.image_path);
    ASSERT_EQ(crop.cols, c.crop_width);
    ASSERT_EQ(crop.rows, c.crop_height);
    cv::Rect roi(static_cast<int>(c.padded_box.x0), static_cast<int>(c.padded_box.y0), crop.cols,
                 crop.rows);
    cv::Mat diff;
    cv::absdiff(crop, src(roi), diff);
    EXPECT_LT(cv::mean(diff)[0], 4.0) << c.audit_key;  // JPEG re-encoding only
    EXPECT_TRUE(c.annotation_class == ObjectClass::kTrafficCone ||
                c.annotation_class == ObjectClass::kPedestrian);
  }
}

// The truck seen by CAM_FRONT and CAM_FRONT_LEFT gets a second view (the other camera) with
// --views 2, its tight box the devkit's box of that camera within 8 px; every other box is seen
// by one camera and keeps its one view. (Only CAM_BACK_LEFT's image is kept, so the truck's
// crops are not cut here; the synthetic dataset's end-to-end tests cut views.)
TEST(RealSample, TheTruckSeenByTwoCamerasGetsTwoViews) {
  RealSample r = Build();
  auto ds = nuscenes::LoadDataset({r.root, "v1.0-trainval"});
  ASSERT_TRUE(ds.ok()) << ds.status().ToString();
  const std::vector<nuscenes::PlannedCrop> one = nuscenes::PlanCrops(**ds, {});
  nuscenes::SelectOptions so;
  so.views = 2;
  const std::vector<nuscenes::PlannedCrop> plan = nuscenes::PlanCrops(**ds, so);
  ASSERT_EQ(plan.size(), one.size() + 1);
  std::vector<CropRecord> truck;
  for (const auto& p : plan) {
    if (p.record.view_rank != 1) continue;
    for (const auto& q : plan) {
      if (q.record.audit_key == p.record.instance_key) truck.push_back(q.record);
    }
    truck.push_back(p.record);
  }
  ASSERT_EQ(truck.size(), 2u);
  EXPECT_EQ(truck[0].category_name, "vehicle.truck");
  EXPECT_EQ((std::set<std::string>{truck[0].camera, truck[1].camera}),
            (std::set<std::string>{"CAM_FRONT", "CAM_FRONT_LEFT"}));
  EXPECT_EQ(truck[1].audit_key, ViewKey(truck[0].audit_key, 1));
  EXPECT_EQ(truck[1].instance_key, truck[0].audit_key);
  EXPECT_EQ(truck[1].annotation_token, truck[0].annotation_token);  // one box, two cameras
  // Ranked by the paper's order: the first view is not worse than the second.
  auto view = [](const CropRecord& c) {
    return nuscenes::BoxView{
        .tight = c.tight_box, .visibility_ratio = c.visibility_ratio, .occluded = c.occluded};
  };
  EXPECT_FALSE(nuscenes::BetterView(view(truck[1]), view(truck[0])));
  // Each view's box is the devkit's box of its camera.
  for (const CropRecord& c : truck) {
    int matched = 0;
    for (size_t i = 0; i < r.coco["annotations"].size(); ++i) {
      const auto& a = r.coco["annotations"][i];
      if (r.box_of_annotation[i] != c.box_index) continue;
      const int cam = r.channel_of_image.at(a["image_id"]);
      if (sim::RealCameraRig()[cam].channel != c.camera) continue;
      const double x = a["bbox"][0], y = a["bbox"][1], w = a["bbox"][2], h = a["bbox"][3];
      EXPECT_NEAR(c.tight_box.x0, x, 8) << c.camera;
      EXPECT_NEAR(c.tight_box.y0, y, 8) << c.camera;
      EXPECT_NEAR(c.tight_box.x1, x + w, 8) << c.camera;
      EXPECT_NEAR(c.tight_box.y1, y + h, 8) << c.camera;
      ++matched;
    }
    EXPECT_EQ(matched, 1) << c.camera;
  }
  EXPECT_NE(CropPath(truck[1].audit_key), CropPath(truck[0].audit_key));
  EXPECT_EQ(CropPath(truck[1].audit_key).find('#'), std::string::npos);
}

}  // namespace
}  // namespace visa::extract

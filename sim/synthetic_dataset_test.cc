#include "sim/synthetic_dataset.h"

#include <gtest/gtest.h>
#include <zip.h>

#include <cstring>
#include <filesystem>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "nuscenes/reader.h"
#include "nuscenes/selection.h"
#include "sim/appearance.h"
#include "sim/synthetic_paint.h"
#include "tests/tooling/subprocess.h"

namespace visa::sim {
namespace {

using nuscenes::Dataset;

// A tiny .npy reader (format 1.0): descr, shape and the raw data.
struct Npy {
  std::string descr;
  std::vector<int64_t> shape;
  std::string data;
};

bool ParseNpy(const std::string& bytes, Npy* out) {
  if (bytes.size() < 10 || bytes.compare(0, 6, "\x93NUMPY") != 0 || bytes[6] != 1) return false;
  const size_t hlen = static_cast<uint8_t>(bytes[8]) | (static_cast<uint8_t>(bytes[9]) << 8);
  if ((10 + hlen) % 64 != 0 || bytes.size() < 10 + hlen) return false;
  const std::string h = bytes.substr(10, hlen);
  size_t d = h.find("'descr': '");
  if (d == std::string::npos || h.find("'fortran_order': False") == std::string::npos) return false;
  out->descr = h.substr(d + 10, h.find('\'', d + 10) - d - 10);
  size_t s = h.find("'shape': (") + 10, e = h.find(')', s);
  std::string dims = h.substr(s, e - s);
  out->shape.clear();
  for (size_t p = 0; p < dims.size();) {
    size_t q = dims.find(',', p);
    std::string t = dims.substr(p, q == std::string::npos ? std::string::npos : q - p);
    if (t.find_first_not_of(' ') != std::string::npos) out->shape.push_back(std::stoll(t));
    if (q == std::string::npos) break;
    p = q + 1;
  }
  out->data = bytes.substr(10 + hlen);
  return true;
}

std::string ZipMember(const std::string& path, const std::string& name) {
  int err = 0;
  zip_t* z = zip_open(path.c_str(), ZIP_RDONLY, &err);
  if (z == nullptr) return "";
  zip_stat_t st;
  std::string out;
  if (zip_stat(z, name.c_str(), 0, &st) == 0) {
    zip_file_t* f = zip_fopen(z, name.c_str(), 0);
    out.resize(st.size);
    if (f == nullptr || zip_fread(f, out.data(), st.size) != static_cast<zip_int64_t>(st.size)) {
      out.clear();
    }
    if (f) zip_fclose(f);
  }
  zip_close(z);
  return out;
}

class SyntheticTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    root_ = new std::string(testing::MakeTempDir("synthetic"));
    GeneratorOptions o;
    o.out = *root_;
    o.scenes = 2;
    o.val_scenes = 1;
    o.samples_per_scene = 3;
    o.objects_per_scene = 30;
    o.seed = 5;
    auto s = GenerateDataset(o);
    ASSERT_TRUE(s.ok()) << s.status().ToString();
    stats_ = new GeneratedStats(*s);
  }
  static std::string* root_;
  static GeneratedStats* stats_;
};
std::string* SyntheticTest::root_ = nullptr;
GeneratedStats* SyntheticTest::stats_ = nullptr;

TEST_F(SyntheticTest, ReaderReadsBackWhatWasGenerated) {
  auto ds = nuscenes::LoadDataset({*root_, "v1.0-trainval"});
  ASSERT_TRUE(ds.ok()) << ds.status().ToString();
  const Dataset& d = **ds;
  EXPECT_EQ(static_cast<int64_t>(d.scenes().size()), stats_->scenes);
  EXPECT_EQ(static_cast<int64_t>(d.samples().size()), stats_->samples);
  EXPECT_EQ(static_cast<int64_t>(d.annotations().size()), stats_->annotations);
  EXPECT_EQ(static_cast<int64_t>(d.instances().size()), stats_->instances);
  EXPECT_GT(stats_->annotations, 20);
  EXPECT_EQ(d.scene(0).name, "scene-0001");  // train names first
  EXPECT_EQ(d.scene(1).name, "scene-0003");  // then val names
  std::set<ObjectClass> classes;
  int not_audited = 0;
  for (size_t a = 0; a < d.annotations().size(); ++a) {
    auto c = d.CategoryOf(static_cast<int>(a)).object_class;
    c ? (void)classes.insert(*c) : (void)++not_audited;
    EXPECT_GE(d.annotation(static_cast<int>(a)).visibility, 1);
  }
  EXPECT_GE(classes.size(), 4u);
  for (const nuscenes::Sample& s : d.samples()) {
    for (int c = 0; c < nuscenes::kNumCameras; ++c) {
      ASSERT_GE(s.cameras[c], 0);
      const std::string path = *root_ + "/" + d.data(s.cameras[c]).filename;
      cv::Mat img = cv::imread(path);
      ASSERT_FALSE(img.empty()) << path;
      EXPECT_EQ(img.cols, 1600);
      EXPECT_EQ(img.rows, 900);
    }
  }
  // Deterministic by seed.
  std::string again = testing::MakeTempDir("synthetic-again");
  GeneratorOptions o;
  o.out = again;
  o.scenes = 2;
  o.val_scenes = 1;
  o.samples_per_scene = 3;
  o.objects_per_scene = 30;
  o.seed = 5;
  o.images = o.occupancy = false;
  ASSERT_TRUE(GenerateDataset(o).ok());
  EXPECT_EQ(testing::ReadFile(again + "/v1.0-trainval/sample_annotation.json"),
            testing::ReadFile(*root_ + "/v1.0-trainval/sample_annotation.json"));
  o.seed = 6;
  ASSERT_TRUE(GenerateDataset(o).ok());
  EXPECT_NE(testing::ReadFile(again + "/v1.0-trainval/sample_annotation.json"),
            testing::ReadFile(*root_ + "/v1.0-trainval/sample_annotation.json"));
}

TEST_F(SyntheticTest, ImagesShowEachBoxInItsClassHueOnADullBackground) {
  auto ds = nuscenes::LoadDataset({*root_, "v1.0-trainval"});
  ASSERT_TRUE(ds.ok());
  const Dataset& d = **ds;
  int checked = 0, right = 0;
  for (const nuscenes::PlannedCrop& p : nuscenes::PlanCrops(d, nuscenes::SelectOptions())) {
    const CropRecord& r = p.record;
    if (r.visibility_ratio < 0.95) continue;
    cv::Mat img = cv::imread(*root_ + "/" + d.data(p.sample_data).filename);
    cv::Mat hsv;
    cv::cvtColor(img, hsv, cv::COLOR_BGR2HSV_FULL);  // hue 0..255
    const int u = static_cast<int>((r.tight_box.x0 + r.tight_box.x1) / 2);
    const int v = static_cast<int>((r.tight_box.y0 + r.tight_box.y1) / 2);
    cv::Vec3b px = hsv.at<cv::Vec3b>(v, u);
    ++checked;
    if (px[1] / 255.0 > kBackgroundMaxSaturation &&
        NearestClassByHue(px[0] * 360.0 / 256.0) == *r.annotation_class) {
      ++right;
    }
  }
  ASSERT_GE(checked, 5);
  EXPECT_GE(right, checked * 9 / 10) << right << " of " << checked;
}

TEST(SyntheticPaint, BackgroundStaysBelowTheSaturationLimit) {
  // With no objects, every pixel of every camera is background (road, sidewalk, terrain, sky).
  SampleToRender s;
  s.ego.translation = {40, RoadCenter(40) - 1.75, 0};
  const std::string dir = testing::MakeTempDir("paint");
  for (const CameraSpec& cam : RealCameraRig()) {
    const std::string path = dir + "/" + cam.channel + ".jpg";
    ASSERT_TRUE(PaintCamera(s, cam, path, 90).ok());
    cv::Mat img = cv::imread(path), hsv;
    ASSERT_EQ(img.cols, 1600);
    cv::cvtColor(img, hsv, cv::COLOR_BGR2HSV_FULL);
    std::vector<cv::Mat> ch;
    cv::split(hsv, ch);
    double max_sat = 0;
    cv::minMaxLoc(ch[1], nullptr, &max_sat);
    EXPECT_LE(max_sat / 255.0, kBackgroundMaxSaturation + 0.03) << cam.channel;  // JPEG noise
  }
}

TEST_F(SyntheticTest, OccupancyLabelsReadBackInBothFormats) {
  auto ds = nuscenes::LoadDataset({*root_, "v1.0-trainval"});
  ASSERT_TRUE(ds.ok());
  const Dataset& d = **ds;
  EXPECT_EQ(stats_->labels, stats_->samples);
  int car_checked = 0;
  for (const nuscenes::Sample& s : d.samples()) {
    const std::string npz =
        *root_ + "/gts/" + d.scene(s.scene).name + "/" + s.token.Hex() + "/labels.npz";
    Npy sem, ml, mc;
    ASSERT_TRUE(ParseNpy(ZipMember(npz, "semantics.npy"), &sem)) << npz;
    ASSERT_TRUE(ParseNpy(ZipMember(npz, "mask_lidar.npy"), &ml));
    ASSERT_TRUE(ParseNpy(ZipMember(npz, "mask_camera.npy"), &mc));
    for (const Npy* n : {&sem, &ml, &mc}) {
      EXPECT_EQ(n->descr, "|u1");
      EXPECT_EQ(n->shape, (std::vector<int64_t>{200, 200, 16}));
      ASSERT_EQ(n->data.size(), 200u * 200 * 16);
    }
    std::array<int64_t, 18> counts{};
    for (char c : sem.data) {
      ASSERT_LT(static_cast<uint8_t>(c), 18);
      ++counts[static_cast<uint8_t>(c)];
    }
    EXPECT_GT(counts[11], 1000);  // road
    EXPECT_GT(counts[13], 100);   // sidewalk
    EXPECT_GT(counts[17], 300000);
    EXPECT_GT(std::count(mc.data.begin(), mc.data.end(), 1), 10000);
    // Each car's centre voxel (ego frame) holds label 4.
    for (int a : s.annotations) {
      if (d.CategoryOf(a).object_class != ObjectClass::kCar) continue;
      Eigen::Vector3d c = d.BoxInEgo(a, s.lidar).center;
      Eigen::Vector3i v = ((c - Eigen::Vector3d(-40, -40, -1)) / 0.4).array().floor().cast<int>();
      if ((v.array() < 0).any() || v.x() >= 200 || v.y() >= 200 || v.z() >= 16) continue;
      EXPECT_EQ(sem.data[(v.x() * 200 + v.y()) * 16 + v.z()], 4);
      ++car_checked;
    }
    // SurroundOcc: (N, 4) int64 of indices and labels, named after the LIDAR_TOP file.
    const std::string npy = *root_ + "/nuscenes_occ/samples/" +
                            std::filesystem::path(d.data(s.lidar).filename).filename().string() +
                            ".npy";
    Npy so;
    ASSERT_TRUE(ParseNpy(testing::ReadFile(npy), &so)) << npy;
    EXPECT_EQ(so.descr, "<i8");
    ASSERT_EQ(so.shape.size(), 2u);
    EXPECT_EQ(so.shape[1], 4);
    ASSERT_EQ(so.data.size(), static_cast<size_t>(so.shape[0]) * 4 * 8);
    std::vector<int64_t> rows(so.shape[0] * 4);
    std::memcpy(rows.data(), so.data.data(), so.data.size());
    bool has_object = false;
    for (size_t i = 0; i < rows.size(); i += 4) {
      ASSERT_TRUE(rows[i] >= 0 && rows[i] < 200 && rows[i + 1] >= 0 && rows[i + 1] < 200 &&
                  rows[i + 2] >= 0 && rows[i + 2] < 16);
      ASSERT_TRUE(rows[i + 3] >= 0 && rows[i + 3] < 17);
      has_object |= rows[i + 3] >= 1 && rows[i + 3] <= 10;
    }
    EXPECT_TRUE(has_object);
  }
  EXPECT_GT(car_checked, 0);
}

}  // namespace
}  // namespace visa::sim

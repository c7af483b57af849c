#include "nuscenes/reader.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <string_view>

#include "nuscenes/test_scenes.h"
#include "sim/nuscenes_tables.h"
#include "tests/tooling/subprocess.h"

namespace visa::nuscenes {
namespace {

using sim::TablesBuilder;

struct Fixture {
  std::string root;
  std::string scene_a, scene_b, car, ped, sample_a1;
};

Fixture Make() {
  Fixture f;
  f.root = visa::testing::MakeTempDir("reader");
  TablesBuilder b(3);
  b.SetRig(sim::RealCameraRig(), sim::RealLidarPose());
  f.scene_a = b.AddScene("scene-0001");
  f.scene_b = b.AddScene("scene-0002");
  f.car = b.AddInstance("vehicle.car");
  f.ped = b.AddInstance("human.pedestrian.adult");
  std::string dog = b.AddInstance("animal");
  for (int i = 0; i < 3; ++i) {
    Pose ego;
    ego.translation = {100.0 + 5 * i, 200, 0};
    ego.rotation = Eigen::Quaterniond(Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitZ()));
    std::string s = b.AddSample(f.scene_a, 1000000 + 500000 * i, ego);
    if (i == 1) f.sample_a1 = s;
    b.AddAnnotation(s, dog, Upright(90, 200, 0.4, 0.8, 0.5), 3, "");
    b.AddAnnotation(s, f.car, Upright(110.0 + 5 * i, 203, 1.9, 4.5, 1.6, 0.3), 40 - i, "4");
  }
  Pose ego;
  std::string s = b.AddSample(f.scene_b, 9000000, ego);
  b.AddAnnotation(s, f.ped, Upright(8, 1, 0.6, 0.7, 1.8), 12, "2");
  b.AddAnnotation(s, "", Upright(12, 0, 0.5, 0.5, 1.0), 0, "1");
  Status st = b.Write(f.root, "v1.0-test");
  EXPECT_TRUE(st.ok()) << st.ToString();
  return f;
}

TEST(Reader, LoadsTablesWithConsistentLinks) {
  Fixture f = Make();
  auto ds = LoadDataset({f.root, "v1.0-test"});
  ASSERT_TRUE(ds.ok()) << ds.status().ToString();
  const Dataset& d = **ds;
  ASSERT_EQ(d.scenes().size(), 2u);
  EXPECT_EQ(d.samples().size(), 4u);
  EXPECT_EQ(d.annotations().size(), 8u);
  EXPECT_EQ(d.sample_data().size(), 4u * 7);  // six cameras and LIDAR_TOP per sample
  int a = d.FindSceneByName("scene-0001");
  ASSERT_GE(a, 0);
  ASSERT_EQ(d.scene(a).samples.size(), 3u);
  const Sample& s1 = d.sample(d.scene(a).samples[1]);
  EXPECT_EQ(s1.token.Hex(), f.sample_a1);
  EXPECT_EQ(s1.frame_index, 1);
  ASSERT_EQ(s1.annotations.size(), 2u);
  const Annotation& car = d.annotation(s1.annotations[1]);
  EXPECT_EQ(car.box_index, 1);
  EXPECT_EQ(car.num_lidar_pts, 39);
  EXPECT_EQ(car.visibility, 4);
  EXPECT_EQ(d.CategoryOf(s1.annotations[1]).object_class, ObjectClass::kCar);
  EXPECT_FALSE(d.CategoryOf(s1.annotations[0]).object_class.has_value());  // animal
  // The track, in time order, linked both ways.
  const Instance& track = d.instance(d.FindInstance(*ParseToken(f.car)));
  ASSERT_EQ(track.annotations.size(), 3u);
  EXPECT_EQ(track.annotations[1], s1.annotations[1]);
  EXPECT_EQ(car.prev, track.annotations[0]);
  EXPECT_EQ(car.next, track.annotations[2]);
  EXPECT_EQ(d.annotation(track.annotations[0]).prev, -1);
  // Every camera and the lidar has a key frame with its calibration.
  for (int c = 0; c < kNumCameras; ++c) {
    ASSERT_GE(s1.cameras[c], 0);
    const SampleData& sd = d.data(s1.cameras[c]);
    EXPECT_EQ(sd.channel, CameraAt(c));
    EXPECT_EQ(sd.width, 1600);
    EXPECT_NE(sd.filename.find(std::string(ChannelName(CameraAt(c)))), std::string::npos);
    EXPECT_GT(d.CalibrationOf(s1.cameras[c]).intrinsic(0, 0), 800);
  }
  ASSERT_GE(s1.lidar, 0);
  // The car is 10 m ahead of the ego (both turned by 0.3 rad), 3 m to the side in global y.
  Box3D ego_box = d.BoxInEgo(s1.annotations[1], s1.lidar);
  Eigen::Vector3d expect =
      Eigen::AngleAxisd(-0.3, Eigen::Vector3d::UnitZ()) * Eigen::Vector3d(10, 3, 0.8);
  EXPECT_TRUE(ego_box.center.isApprox(expect, 1e-9));
  // Instance-less box: no instance.
  const Sample& sb = d.sample(d.scene(d.FindSceneByName("scene-0002")).samples[0]);
  EXPECT_EQ(d.annotation(sb.annotations[1]).instance, -1);
}

TEST(Reader, KeepsOnlyTheScenesAskedFor) {
  Fixture f = Make();
  LoadOptions o{f.root, "v1.0-test"};
  o.scene_names = std::vector<std::string>{"scene-0002"};
  auto ds = LoadDataset(o);
  ASSERT_TRUE(ds.ok()) << ds.status().ToString();
  EXPECT_EQ((*ds)->scenes().size(), 1u);
  EXPECT_EQ((*ds)->samples().size(), 1u);
  EXPECT_EQ((*ds)->annotations().size(), 2u);
  EXPECT_EQ((*ds)->sample_data().size(), 7u);
  o.scene_names = std::vector<std::string>{"scene-0002", "scene-0999"};
  Status st = LoadDataset(o).status();
  EXPECT_EQ(st.code(), StatusCode::kInvalidArgument);
  EXPECT_NE(st.message().find("scene-0999"), std::string::npos) << st.ToString();
  o.skip_missing_scenes = true;  // a split's list over a partial dataset
  ds = LoadDataset(o);
  ASSERT_TRUE(ds.ok()) << ds.status().ToString();
  EXPECT_EQ((*ds)->scenes().size(), 1u);
}

TEST(Reader, BadTablesAreErrorsNamingTheFile) {
  Fixture f = Make();
  EXPECT_EQ(LoadDataset({f.root, "v1.0-mini"}).status().code(), StatusCode::kNotFound);
  const std::string ann = f.root + "/v1.0-test/sample_annotation.json";
  std::string text = visa::testing::ReadFile(ann);
  std::string broken = text;
  broken.replace(broken.find("\"sample_token\": \"") + 17, 4, "zzzz");
  std::ofstream(ann) << broken;
  Status st = LoadDataset({f.root, "v1.0-test"}).status();
  EXPECT_EQ(st.code(), StatusCode::kInvalidArgument);
  EXPECT_NE(st.message().find("sample_annotation.json"), std::string::npos) << st.ToString();
  EXPECT_NE(st.message().find("sample_token"), std::string::npos) << st.ToString();
  std::ofstream(ann) << text.substr(0, text.size() / 2);  // truncated file
  st = LoadDataset({f.root, "v1.0-test"}).status();
  EXPECT_EQ(st.code(), StatusCode::kInvalidArgument) << st.ToString();
  std::ofstream(ann) << "[{\"token\": 5}]";
  st = LoadDataset({f.root, "v1.0-test"}).status();
  EXPECT_EQ(st.code(), StatusCode::kInvalidArgument) << st.ToString();
}

// Paths and directory names taken from the tables must stay under the dataroot: a key-frame
// sample_data filename that climbs out or is absolute, and a scene name that is not a plain
// directory name, are INVALID_ARGUMENT naming the file and the field.
TEST(Reader, TablePathsThatLeaveTheDatarootAreRefused) {
  struct Case {
    const char* table;
    std::string field, bad;
  };
  const Case cases[] = {
      {"sample_data", "\"filename\": \"", "../../../etc/passwd#"},
      {"sample_data", "\"filename\": \"", "/etc/passwd#"},
      {"scene", "\"name\": \"", "../../x#"},
  };
  for (const Case& c : cases) {
    Fixture f = Make();
    const std::string path = f.root + "/v1.0-test/" + c.table + ".json";
    std::string text = visa::testing::ReadFile(path);
    size_t at = text.find(c.field);
    ASSERT_NE(at, std::string::npos) << c.table;
    at += c.field.size();
    size_t end = text.find('"', at);
    // The bad value replaces the whole field value ('#' keeps it a distinct name).
    text.replace(at, end - at, c.bad);
    std::ofstream(path) << text;
    Status st = LoadDataset({f.root, "v1.0-test"}).status();
    EXPECT_EQ(st.code(), StatusCode::kInvalidArgument) << c.bad;
    EXPECT_NE(st.message().find(std::string(c.table) + ".json"), std::string::npos)
        << st.ToString();
    EXPECT_NE(st.message().find(c.bad.substr(0, 10)), std::string::npos) << st.ToString();
  }
}

// A number field holding what its type cannot: a double int64 cannot hold (1.5e47, which a
// static_cast made undefined behaviour), an integer past int's range in an int field (2^32 + 1
// would have wrapped to 1), a fraction where an integer belongs. Each is INVALID_ARGUMENT naming
// the table and the field; an integral double (12.0, as some writers store integers) is taken.
TEST(Reader, NumbersOutsideTheirFieldsRangeAreRefusedNamingTheField) {
  struct Case {
    const char* table;
    const char* field;
    const char* value;
  };
  const Case cases[] = {
      {"sample", "timestamp", "153240294444444444444444444444444444444427647951"},
      {"sample", "timestamp", "1.5324e47"},
      {"sample", "timestamp", "-1e300"},
      {"sample", "timestamp", "1000000.5"},
      {"sample_data", "width", "4294967297"},
      {"sample_data", "height", "1e300"},
      {"sample_data", "timestamp", "9.3e18"},
      {"ego_pose", "timestamp", "1e19"},
      {"sample_annotation", "num_lidar_pts", "3000000000"},
      {"sample_annotation", "num_radar_pts", "-2147483649"},
      {"scene", "nbr_samples", "2147483648.0"},
      {"instance", "nbr_annotations", "5e9"},
  };
  for (const Case& c : cases) {
    Fixture f = Make();
    const std::string path = f.root + "/v1.0-test/" + c.table + ".json";
    std::string text = visa::testing::ReadFile(path);
    const std::string key = std::string("\"") + c.field + "\": ";
    size_t at = text.find(key);
    ASSERT_NE(at, std::string::npos) << c.table << " " << c.field;
    at += key.size();
    const size_t end = text.find_first_of(",}", at);
    text.replace(at, end - at, c.value);
    std::ofstream(path) << text;
    Status st = LoadDataset({f.root, "v1.0-test"}).status();
    EXPECT_EQ(st.code(), StatusCode::kInvalidArgument)
        << c.table << " " << c.field << " " << c.value;
    EXPECT_NE(st.message().find(std::string(c.table) + ".json"), std::string::npos)
        << st.ToString();
    EXPECT_NE(st.message().find(c.field), std::string::npos) << st.ToString();
  }
}

TEST(Reader, AnIntegralDoubleIsTakenAsAnInteger) {
  Fixture f = Make();
  const std::string path = f.root + "/v1.0-test/sample_data.json";
  std::string text = visa::testing::ReadFile(path);
  const std::string key = "\"width\": ";
  size_t at = text.find(key) + key.size();
  text.replace(at, text.find_first_of(",}", at) - at, "1600.0");
  std::ofstream(path) << text;
  auto ds = LoadDataset({f.root, "v1.0-test"});
  ASSERT_TRUE(ds.ok()) << ds.status().ToString();
  EXPECT_EQ((*ds)->sample_data().front().width, 1600);
}

// The reader fuzzer's regression inputs (its input format: the nine tables, NUL-separated, in
// the reader's order) replayed as a unit test: the crash a fuzzing run found (a sample
// timestamp of 1.5e47 in sample_data) and a minimal version of it.
TEST(Reader, FuzzerRegressionInputsAreRefusedNamingTheField) {
  constexpr const char* kTables[] = {"category", "sensor",   "calibrated_sensor",
                                     "scene",    "sample",   "sample_data",
                                     "ego_pose", "instance", "sample_annotation"};
  for (const char* name : {"crash-timestamp-1.5e47", "minimal-timestamp-1.5e47"}) {
    const std::string input =
        visa::testing::ReadFile(std::string(VISA_READER_CORPUS_DIR) + "/" + name);
    ASSERT_FALSE(input.empty()) << name;
    const std::string root = visa::testing::MakeTempDir("reader-regression");
    std::filesystem::create_directories(root + "/v1.0-fuzz");
    size_t pos = 0;
    for (const char* table : kTables) {
      if (pos > input.size()) break;
      size_t nul = input.find('\0', pos);
      if (nul == std::string::npos) nul = input.size();
      std::ofstream(root + "/v1.0-fuzz/" + table + ".json", std::ios::binary)
          << std::string_view(input).substr(pos, nul - pos);
      pos = nul + 1;
    }
    Status st = LoadDataset({root, "v1.0-fuzz"}).status();
    EXPECT_EQ(st.code(), StatusCode::kInvalidArgument) << name << ": " << st.ToString();
    EXPECT_NE(st.message().find("sample_data.json"), std::string::npos) << st.ToString();
    EXPECT_NE(st.message().find("timestamp"), std::string::npos) << st.ToString();
  }
}

// A field an element lacks is absent, never the previous element's value: a later key frame
// without its filename or its calibrated_sensor_token, a later annotation without its
// sample_token, are INVALID_ARGUMENT naming the field. (Carrying the filename over once read
// freed parser memory: found by nuscenes_reader_fuzzer.)
TEST(Reader, AFieldAnElementLacksIsNotTakenFromThePreviousOne) {
  struct Case {
    const char* table;
    const char* field;
  };
  const Case cases[] = {
      {"sample_data", "filename"},           {"sample_data", "calibrated_sensor_token"},
      {"sample_annotation", "sample_token"}, {"sample", "scene_token"},
      {"instance", "category_token"},        {"calibrated_sensor", "sensor_token"},
  };
  for (const Case& c : cases) {
    Fixture f = Make();
    const std::string path = f.root + "/v1.0-test/" + c.table + ".json";
    std::string text = visa::testing::ReadFile(path);
    const std::string key = std::string("\"") + c.field + "\"";
    size_t first = text.find(key);
    ASSERT_NE(first, std::string::npos) << c.table;
    size_t second = text.find(key, first + 1);
    ASSERT_NE(second, std::string::npos) << c.table;
    text[second + 1] = 'X';  // renamed: an unknown key, so the element has no such field
    std::ofstream(path) << text;
    Status st = LoadDataset({f.root, "v1.0-test"}).status();
    EXPECT_EQ(st.code(), StatusCode::kInvalidArgument) << c.table << " " << c.field;
    EXPECT_NE(st.message().find(std::string(c.table) + ".json"), std::string::npos)
        << st.ToString();
    EXPECT_NE(st.message().find(c.field), std::string::npos) << st.ToString();
  }
}

}  // namespace
}  // namespace visa::nuscenes

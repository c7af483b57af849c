// `visa eval` (protocols, overrides, rollout) and `visa report` as a user runs them: the real
// binary on real files (nuScenes tables, Occ3D labels.npz) made here with known answers.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include "nuscenes/geometry.h"
#include "sim/npy_writer.h"
#include "sim/nuscenes_tables.h"
#include "tests/tooling/subprocess.h"

namespace {

namespace fs = std::filesystem;
using nlohmann::json;
using visa::testing::MakeTempDir;
using visa::testing::ReadFile;
using visa::testing::RunProcess;

constexpr int kNx = 200, kNy = 200, kNz = 16;
constexpr int64_t kVoxels = int64_t{kNx} * kNy * kNz;

int64_t Flat(int i, int j, int k) { return (int64_t{i} * kNy + j) * kNz + k; }
Eigen::Vector3d Center(int i, int j, int k) {
  return {(i + 0.5) * 0.4 - 40, (j + 0.5) * 0.4 - 40, (k + 0.5) * 0.4 - 1};
}

void WriteLabels(const std::string& path, const std::vector<uint8_t>& sem,
                 const std::vector<uint8_t>& mask_lidar, const std::vector<uint8_t>& mask_camera) {
  fs::create_directories(fs::path(path).parent_path());
  const std::vector<int64_t> shape = {kNx, kNy, kNz};
  ASSERT_TRUE(visa::sim::WriteNpz(
                  path, {{"semantics", visa::sim::NpyBytes("|u1", shape, sem.data(), sem.size())},
                         {"mask_lidar",
                          visa::sim::NpyBytes("|u1", shape, mask_lidar.data(), mask_lidar.size())},
                         {"mask_camera", visa::sim::NpyBytes("|u1", shape, mask_camera.data(),
                                                             mask_camera.size())}})
                  .ok());
}

json ReadJson(const std::string& path) { return json::parse(ReadFile(path)); }

// One frame, gt -> pred: car -> car x4 and car -> free x2 inside both masks; others -> others
// x2 in the camera mask only; barrier -> barrier x3 outside both masks; free -> bus x2 in the
// lidar mask only. Every other voxel free -> free, in no mask.
TEST(EvalE2eTest, EachProtocolScoresAsItsCodebaseAndFlagsOverride) {
  std::string dir = MakeTempDir("visa_eval_protocols");
  std::vector<uint8_t> gt(kVoxels, 17), pred(kVoxels, 17), ml(kVoxels, 0), mc(kVoxels, 0);
  int k = 0;
  auto put = [&](int g, int p, int n, bool lidar, bool camera) {
    for (int c = 0; c < n; ++c, ++k) {
      int64_t v = Flat(100, 100 + k / 16, k % 16);
      gt[v] = g, pred[v] = p, ml[v] = lidar, mc[v] = camera;
    }
  };
  put(4, 4, 4, true, true);
  put(4, 17, 2, true, true);
  put(0, 0, 2, false, true);
  put(1, 1, 3, false, false);
  put(17, 3, 2, true, false);
  const std::string rel = "scene-0001/0123456789abcdef0123456789abcdef/labels.npz";
  WriteLabels(dir + "/gt/" + rel, gt, ml, mc);
  WriteLabels(dir + "/pred/" + rel, pred, ml, mc);
  auto eval = [&](std::vector<std::string> extra) {
    std::vector<std::string> argv = {VISA_BIN, "eval",      "--pred", dir + "/pred",
                                     "--gt",   dir + "/gt", "--json", dir + "/m.json"};
    argv.insert(argv.end(), extra.begin(), extra.end());
    visa::testing::RunResult r = RunProcess(argv);
    EXPECT_EQ(r.exit_code, 0) << r.err;
    return std::make_pair(r.out, ReadJson(dir + "/m.json"));
  };
  // OccWorld: every voxel; others 100, car 4/6, barrier 100, bus predicted but absent -> 100,
  // the 13 other absent classes 100: mIoU over 17.
  auto [ow_out, ow] = eval({"--protocol", "occworld"});
  EXPECT_EQ(ow["all"]["voxels"], kVoxels);
  EXPECT_NEAR(ow["all"]["class_iou"]["car"].get<double>(), 100.0 * 4 / 6, 1e-9);
  EXPECT_NEAR(ow["all"]["miou"].get<double>(), (100.0 * 4 / 6 + 16 * 100) / 17, 1e-9);
  EXPECT_NE(ow_out.find("classes 0-16 (17), mask none"), std::string::npos) << ow_out;
  // Occ3D: the camera mask (8 voxels); bus not in it; barrier outside: only others and car.
  auto [o3_out, o3] = eval({"--protocol", "occ3d"});
  EXPECT_EQ(o3["all"]["voxels"], 8);
  EXPECT_TRUE(o3["all"]["class_iou"]["bus"].is_null());
  EXPECT_NEAR(o3["all"]["miou"].get<double>(), (100.0 + 100.0 * 4 / 6) / 2, 1e-9);
  EXPECT_NE(o3_out.find("mask camera"), std::string::npos);
  // Occ3D's rules over the 16 foreground classes: car alone.
  auto [fg_out, fg] = eval({"--protocol", "occ3d", "--classes", "1-16"});
  EXPECT_NEAR(fg["all"]["miou"].get<double>(), 100.0 * 4 / 6, 1e-9);
  EXPECT_EQ(fg["spec"]["classes"].size(), 16u);
  // The lidar mask: car and the free -> bus voxels; bus predicted, absent: 0 under "skip".
  auto [li_out, li] = eval({"--protocol", "occ3d", "--mask", "lidar"});
  EXPECT_EQ(li["all"]["voxels"], 8);
  EXPECT_DOUBLE_EQ(li["all"]["class_iou"]["bus"].get<double>(), 0.0);
  // The same with OccWorld's absent rule: bus counts 100.
  auto [lf_out, lf] = eval({"--protocol", "occ3d", "--mask", "lidar", "--absent", "full"});
  EXPECT_DOUBLE_EQ(lf["all"]["class_iou"]["bus"].get<double>(), 100.0);
  // Usage errors name the flag.
  auto bad = RunProcess({VISA_BIN, "eval", "--pred", dir + "/pred", "--gt", dir + "/gt",
                         "--protocol", "occ3d", "--classes", "1-17"});
  EXPECT_EQ(bad.exit_code, 2);
  EXPECT_NE(bad.err.find("--classes"), std::string::npos);
  auto nomask = RunProcess({VISA_BIN, "eval", "--pred", dir + "/pred", "--gt", dir + "/gt",
                            "--protocol", "gaussianformer", "--mask", "camera"});
  EXPECT_EQ(nomask.exit_code, 2);
  EXPECT_NE(nomask.err.find("no camera or lidar mask"), std::string::npos) << nomask.err;
  // Nothing to evaluate is an error, not an empty table.
  fs::create_directories(dir + "/empty");
  auto none = RunProcess({VISA_BIN, "eval", "--pred", dir + "/empty", "--gt", dir + "/gt",
                          "--protocol", "occ3d", "--allow-missing"});
  EXPECT_EQ(none.exit_code, 1);
  EXPECT_NE(none.err.find("nothing was evaluated"), std::string::npos) << none.err;
  fs::remove_all(dir);
}

// The static world of trainer/rollout_test.cc (one car block, global x 4..8, y -2..2, z
// -0.2..1.4) seen from three ego poses on the voxel lattice, as a three-sample scene.
int WorldLabel(const Eigen::Vector3d& g) {
  return g.x() >= 4 && g.x() < 8 && g.y() >= -2 && g.y() < 2 && g.z() >= -0.2 && g.z() < 1.4 ? 4
                                                                                             : 17;
}

TEST(EvalE2eTest, RolloutOfAPerfectStaticPredictionScoresFullAtEveryHorizon) {
  std::string dir = MakeTempDir("visa_eval_rollout");
  visa::sim::TablesBuilder b(11);
  b.SetRig(visa::sim::RealCameraRig(), visa::sim::RealLidarPose());
  std::string scene = b.AddScene("scene-0001");
  std::vector<visa::nuscenes::Pose> poses(3);
  poses[1].translation = {0.8, 0, 0};
  poses[2].translation = {0.8, 0.4, 0};
  poses[2].rotation = Eigen::Quaterniond(Eigen::AngleAxisd(M_PI / 2, Eigen::Vector3d::UnitZ()));
  std::vector<std::string> tokens;
  for (int s = 0; s < 3; ++s) tokens.push_back(b.AddSample(scene, 1000000 + 500000 * s, poses[s]));
  ASSERT_TRUE(b.Write(dir + "/nus", "v1.0-mini").ok());
  std::vector<uint8_t> ones(kVoxels, 1);
  for (int s = 0; s < 3; ++s) {
    std::vector<uint8_t> sem(kVoxels);
    for (int i = 0; i < kNx; ++i)
      for (int j = 0; j < kNy; ++j)
        for (int k = 0; k < kNz; ++k)
          sem[Flat(i, j, k)] = WorldLabel(poses[s].ToParent(Center(i, j, k)));
    const std::string rel = "scene-0001/" + tokens[s] + "/labels.npz";
    WriteLabels(dir + "/gt/" + rel, sem, ones, ones);
    WriteLabels(dir + "/pred/" + rel, sem, ones, ones);
  }
  auto r = RunProcess({VISA_BIN,     "eval",       "--pred",    dir + "/pred", "--gt",
                       dir + "/gt",  "--protocol", "occ3d",     "--method",    "perfect",
                       "--run",      "1",          "--rollout", "3,2,1",       "--dataroot",
                       dir + "/nus", "--version",  "v1.0-mini", "--json",      dir + "/run1.json"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  json j = ReadJson(dir + "/run1.json");
  ASSERT_EQ(j["rollout"].size(), 3u);
  const json& h1 = j["rollout"][0];
  EXPECT_EQ(h1["horizon"], 1);
  EXPECT_EQ(h1["frames"], 2);
  EXPECT_EQ(h1["skipped_end_of_scene"], 1);
  EXPECT_NEAR(h1["all"]["class_iou"]["car"].get<double>(), 100.0, 1e-9);
  EXPECT_NEAR(h1["all"]["iou"].get<double>(), 100.0, 1e-9);
  const json& h2 = j["rollout"][1];
  EXPECT_EQ(h2["horizon"], 2);
  EXPECT_EQ(h2["frames"], 1);
  EXPECT_EQ(h2["skipped_end_of_scene"], 2);
  EXPECT_NEAR(h2["all"]["class_iou"]["car"].get<double>(), 100.0, 1e-9);
  EXPECT_NE(r.out.find("rollout +2 (1.00 s): 1 frames; skipped 2 at the end of a scene"),
            std::string::npos)
      << r.out;
  // A horizon with no frames is still in the JSON, with its skip counts and null figures.
  const json& h3 = j["rollout"][2];
  EXPECT_EQ(h3["horizon"], 3);
  EXPECT_EQ(h3["frames"], 0);
  EXPECT_EQ(h3["skipped_end_of_scene"], 3);
  EXPECT_TRUE(h3["all"].is_null());
  EXPECT_NE(r.err.find("rollout +3: 0 frames evaluated"), std::string::npos) << r.err;
  // The figure: a PNG of the four metrics against the horizon, beside the JSON.
  cv::Mat png = cv::imread(dir + "/run1.rollout.png");
  ASSERT_FALSE(png.empty());
  EXPECT_EQ(png.cols, 840);
  // Without the dataroot the rollout cannot know the poses.
  auto nodata = RunProcess({VISA_BIN, "eval", "--pred", dir + "/pred", "--gt", dir + "/gt",
                            "--protocol", "occ3d", "--rollout", "1"});
  EXPECT_EQ(nodata.exit_code, 2);
  EXPECT_NE(nodata.err.find("--dataroot"), std::string::npos);

  // Two runs of two methods into the paper's tables, with the rollout as the third.
  json worse = j;
  worse["method"] = "shifted";
  worse["all"]["miou"] = 40.0;
  worse["rollout"][0]["all"]["miou"] = 30.0;
  for (int run = 1; run <= 2; ++run) {
    json a = j, w = worse;
    a["run"] = w["run"] = std::to_string(run);
    a["all"]["miou"] = 50.0 + run;  // 51, 52: mean 51.5, std 0.71
    std::ofstream(dir + "/a" + std::to_string(run) + ".json") << a.dump();
    std::ofstream(dir + "/w" + std::to_string(run) + ".json") << w.dump();
  }
  auto md = RunProcess({VISA_BIN, "report", dir + "/a1.json", dir + "/a2.json", dir + "/w1.json",
                        dir + "/w2.json", "--baseline", "shifted"});
  ASSERT_EQ(md.exit_code, 0) << md.err;
  EXPECT_NE(md.out.find("| perfect | 2 |"), std::string::npos) << md.out;
  EXPECT_NE(md.out.find("51.50 ± 0.71"), std::string::npos) << md.out;
  EXPECT_NE(md.out.find("+11.50"), std::string::npos) << md.out;  // 51.5 - 40
  EXPECT_NE(md.out.find("Ego-motion-compensated static-world rollout"), std::string::npos);
  EXPECT_NE(md.out.find("| 0.5 s | shifted |"), std::string::npos);

  // The LaTeX output compiles as a table body of a paper.
  auto tex = RunProcess({VISA_BIN, "report", dir + "/a1.json", dir + "/a2.json", dir + "/w1.json",
                         "--format", "latex", "--out", dir + "/tables.tex"});
  ASSERT_EQ(tex.exit_code, 0) << tex.err;
  std::ofstream(dir + "/paper.tex") << "\\documentclass{article}\n\\begin{document}\n\\begin{table}"
                                       "\\tiny\\input{tables.tex}\\end{table}\n"
                                       "\\end{document}\n";
  auto pdf = RunProcess({"/bin/sh", "-c",
                         "cd '" + dir +
                             "' && pdflatex -interaction=nonstopmode -halt-on-error "
                             "paper.tex > latex.log 2>&1; echo $?"});
  EXPECT_EQ(pdf.out, "0\n") << ReadFile(dir + "/latex.log");
  EXPECT_TRUE(fs::exists(dir + "/paper.pdf"));

  // Runs under different protocols do not share a table; the message names the file.
  json other = j;
  other["protocol"] = "occworld";
  std::ofstream(dir + "/o.json") << other.dump();
  auto mixed = RunProcess({VISA_BIN, "report", dir + "/a1.json", dir + "/o.json"});
  EXPECT_EQ(mixed.exit_code, 1);
  EXPECT_NE(mixed.err.find("o.json"), std::string::npos) << mixed.err;
  fs::remove_all(dir);
}

}  // namespace

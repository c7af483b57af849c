// `visa eval --forecast` and the protocols of SurroundOcc-label codebases as a user runs them:
// the real binary on the demo's data (visa_gen_dataset: nuScenes tables, Occ3D labels.npz and
// SurroundOcc .npy labels), with forecasts made by shifting the ground truth.
#include <gtest/gtest.h>

#include <filesystem>
#include <nlohmann/json.hpp>

#include "sim/npy_writer.h"
#include "tests/tooling/subprocess.h"

namespace {

namespace fs = std::filesystem;
using nlohmann::json;
using visa::testing::MakeTempDir;
using visa::testing::ReadFile;
using visa::testing::RunProcess;

// One scene of eight key frames, with labels in both formats.
std::string GenerateDemo() {
  std::string root = MakeTempDir("visa_eval_forecast");
  auto r = RunProcess({GEN_BIN, "--out", root + "/nus", "--version", "v1.0-mini", "--scenes", "1",
                       "--val-scenes", "1", "--samples-per-scene", "8", "--seed", "3",
                       "--no-images", "--threads", "1"});
  EXPECT_EQ(r.exit_code, 0) << r.err;
  return root;
}

// PRED/<k>/<rel> = the label at rel, for every label file under `labels`: the forecast for t+k
// is then t+k's own ground truth.
void ShiftGroundTruth(const fs::path& labels, const fs::path& pred, std::vector<int> horizons) {
  for (int k : horizons) {
    for (const auto& e : fs::recursive_directory_iterator(labels)) {
      if (!e.is_regular_file()) continue;
      fs::path to = pred / std::to_string(k) / fs::relative(e.path(), labels);
      fs::create_directories(to.parent_path());
      fs::copy_file(e.path(), to, fs::copy_options::overwrite_existing);
    }
  }
}

json ReadJson(const std::string& path) { return json::parse(ReadFile(path)); }

TEST(EvalForecastE2eTest, ShiftedGroundTruthScoresFullAndACorruptedHorizonScoresZero) {
  const std::string dir = GenerateDemo();
  const fs::path gts = fs::path(dir) / "nus/gts", pred = fs::path(dir) / "pred";
  ShiftGroundTruth(gts, pred, {1, 2, 3, 4, 5, 6});
  auto eval = [&](const std::string& protocol, const std::string& out) {
    return RunProcess({VISA_BIN,     "eval",       "--pred",    pred.string(), "--gt",
                       gts.string(), "--protocol", protocol,    "--forecast",  "1,2,3,4,5,6",
                       "--dataroot", dir + "/nus", "--version", "v1.0-mini",   "--method",
                       "shifted",    "--run",      "1",         "--json",      out});
  };
  auto r = eval("occworld", dir + "/ow.json");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  json j = ReadJson(dir + "/ow.json");
  ASSERT_EQ(j["forecast"].size(), 6u);
  for (const json& h : j["forecast"]) {
    // Start frames 0 and 1 reach t+6 in the scene of 8; frames 2..7 are left out of every
    // horizon, so each horizon has the same 2.
    EXPECT_EQ(h["frames"], 2) << h.dump();
    EXPECT_EQ(h["skipped_end_of_scene"], 6);
    EXPECT_DOUBLE_EQ(h["all"]["iou"].get<double>(), 100.0);
    EXPECT_DOUBLE_EQ(h["all"]["miou"].get<double>(), 100.0);
  }
  EXPECT_TRUE(j["all"].is_null());
  EXPECT_DOUBLE_EQ(j["forecast_summary"]["miou"].get<double>(), 100.0);
  EXPECT_NE(r.out.find("OccWorld summary (mean of 1 s, 2 s, 3 s): IoU 100.00   mIoU 100.00"),
            std::string::npos)
      << r.out;
  EXPECT_NE(r.out.find("forecast: 2 of 8 start frames"), std::string::npos) << r.out;

  // A known corruption: every forecast for +2 (1 s) predicts free everywhere. Under occ3d no
  // class is then hit or predicted: IoU 0, mIoU 0 (classes absent from both left out), and the
  // summary of 1 s, 2 s, 3 s is (0 + 100 + 100) / 3.
  for (const auto& e : fs::recursive_directory_iterator(pred / "2")) {
    if (e.path().filename() != "labels.npz") continue;
    std::vector<uint8_t> free(640000, 17), ones(640000, 1);
    const std::vector<int64_t> shape = {200, 200, 16};
    ASSERT_TRUE(visa::sim::WriteNpz(
                    e.path().string(),
                    {{"semantics", visa::sim::NpyBytes("|u1", shape, free.data(), free.size())}})
                    .ok());
  }
  r = eval("occ3d", dir + "/o3.json");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  j = ReadJson(dir + "/o3.json");
  EXPECT_DOUBLE_EQ(j["forecast"][1]["all"]["iou"].get<double>(), 0.0);
  EXPECT_DOUBLE_EQ(j["forecast"][1]["all"]["miou"].get<double>(), 0.0);
  EXPECT_DOUBLE_EQ(j["forecast"][0]["all"]["miou"].get<double>(), 100.0);
  EXPECT_NEAR(j["forecast_summary"]["iou"].get<double>(), 200.0 / 3, 1e-9);

  // `visa report` tabulates forecast runs, with OccWorld's summary row.
  auto rep = RunProcess({VISA_BIN, "report", dir + "/o3.json"});
  ASSERT_EQ(rep.exit_code, 0) << rep.err;
  EXPECT_NE(rep.out.find("OccWorld-style forecast"), std::string::npos) << rep.out;
  EXPECT_NE(rep.out.find("| 1.0 s | shifted | 0.00 | 0.00 |"), std::string::npos) << rep.out;
  EXPECT_NE(rep.out.find("| mean 1-3 s | shifted | 66.67 |"), std::string::npos) << rep.out;
  EXPECT_EQ(rep.out.find("Main results"), std::string::npos);  // no per-frame figures
  // A missing forecast is named; --rollout and --forecast together are refused.
  fs::remove_all(pred / "6");
  r = eval("occworld", dir + "/x.json");
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("PRED/<k>/"), std::string::npos) << r.err;
  auto both =
      RunProcess({VISA_BIN, "eval", "--pred", pred.string(), "--gt", gts.string(), "--protocol",
                  "occworld", "--forecast", "1", "--rollout", "1", "--dataroot", dir + "/nus"});
  EXPECT_EQ(both.exit_code, 2);
  fs::remove_all(dir);
}

TEST(EvalForecastE2eTest, SurroundOccLabelProtocolsAndTheEmptyLabelConventions) {
  const std::string dir = GenerateDemo();
  const fs::path labels = fs::path(dir) / "nus/nuscenes_occ/samples";
  auto eval = [&](const std::string& pred, const std::string& protocol) {
    return RunProcess({VISA_BIN, "eval", "--pred", pred, "--gt", labels.string(), "--protocol",
                       protocol, "--json", dir + "/m.json"});
  };
  // The labels as their own prediction (sparse rows, 17-empty): every 17-empty protocol gives
  // 100 on the geometry; GaussianWorld's mean counts an absent class 0, GaussianFormer's 100.
  for (const char* p : {"gaussianformer", "gaussianworld"}) {
    auto r = eval(labels.string(), p);
    ASSERT_EQ(r.exit_code, 0) << p << ": " << r.err;
    json j = ReadJson(dir + "/m.json");
    EXPECT_NEAR(j["all"]["iou"].get<double>(), 100.0, 1e-9) << p;
    EXPECT_EQ(j["protocol"], p);
  }
  // SurroundOcc's own evaluation reads the sparse rows with absent voxels 0 = empty.
  auto so = eval(labels.string(), "surroundocc");
  ASSERT_EQ(so.exit_code, 0) << so.err;
  EXPECT_NEAR(ReadJson(dir + "/m.json")["all"]["iou"].get<double>(), 100.0, 1e-9);
  // A dense 17-empty prediction under surroundocc names the renamed protocol; a dense 0-empty
  // one under gaussianformer names surroundocc.
  std::vector<uint8_t> free(640000, 17), zero(640000, 0);
  const std::vector<int64_t> shape = {200, 200, 16};
  for (const auto& e : fs::directory_iterator(labels)) {
    fs::create_directories(dir + "/p17");
    fs::create_directories(dir + "/p0");
    ASSERT_TRUE(visa::sim::WriteFile(dir + "/p17/" + e.path().filename().string(),
                                     visa::sim::NpyBytes("|u1", shape, free.data(), free.size()))
                    .ok());
    ASSERT_TRUE(visa::sim::WriteFile(dir + "/p0/" + e.path().filename().string(),
                                     visa::sim::NpyBytes("|u1", shape, zero.data(), zero.size()))
                    .ok());
  }
  auto old_name = eval(dir + "/p17", "surroundocc");
  EXPECT_EQ(old_name.exit_code, 1);
  EXPECT_NE(old_name.err.find("--protocol gaussianformer"), std::string::npos) << old_name.err;
  auto zero_empty = eval(dir + "/p0", "gaussianformer");
  EXPECT_EQ(zero_empty.exit_code, 1);
  EXPECT_NE(zero_empty.err.find("--protocol surroundocc"), std::string::npos) << zero_empty.err;
  auto ok = eval(dir + "/p0", "surroundocc");  // all empty: 0-empty is what it reads
  EXPECT_EQ(ok.exit_code, 0) << ok.err;
  EXPECT_DOUBLE_EQ(ReadJson(dir + "/m.json")["all"]["iou"].get<double>(), 0.0);
  fs::remove_all(dir);
}

}  // namespace

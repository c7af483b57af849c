// `visa loss` and `visa eval` as a user runs them: real processes, real files.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <regex>

#include "tests/tooling/subprocess.h"
#include "tests/tooling/test_data.h"
#include "trainer/npy.h"
#include "trainer/occupancy_labels.h"

namespace {

namespace fs = std::filesystem;
using nlohmann::json;
using visa::testing::MakeTempDir;
using visa::testing::RunProcess;

TEST(TrainerCliTest, LossPrintsLossesAndGradient) {
  std::string dir = MakeTempDir("visa_loss_e2e");
  json rows = json::array();
  for (int v = 0; v < 5; ++v) {
    std::vector<double> z(18, 0.0);
    z[3] = 1.0 + v;  // bus channel
    rows.push_back(z);
  }
  json audit = {{"crop", {{"audit_key", "bus-1"}}},
                {"status", "valid"},
                {"audit",
                 {{"nuScenes_class", "truck"},
                  {"class_confidence", 0.6},
                  {"possible_confusions", {{{"class", "bus"}, {"confidence", 0.4}}}},
                  {"visual_reliability", 0.9},
                  {"attributes",
                   {{"vehicle_like", true},
                    {"large_vehicle", true},
                    {"long_body", true},
                    {"box_shaped_object", true},
                    {"two_wheeler", false},
                    {"vulnerable_road_user", false},
                    {"traffic_control_object", false},
                    {"construction_like_object", false},
                    {"static_obstacle", false},
                    {"thin_vertical_object", false}}}}}};
  json in = {{"boxes", {{{"instance_token", "bus-1"}, {"class", "bus"}, {"logits", rows}}}},
             {"audits", {audit}}};
  std::ofstream(dir + "/frame.json") << in.dump();
  auto r = RunProcess({VISA_BIN, "loss", "--in", dir + "/frame.json"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  json out = json::parse(r.out);
  EXPECT_GT(out["losses"]["tax"].get<double>(), 0);
  EXPECT_EQ(out["counts"]["tax_boxes"], 1);
  EXPECT_EQ(out["gradient"][0]["grad"].size(), 5u);
  EXPECT_EQ(out["gradient"][0]["grad"][0].size(), 18u);
  // stdin, and a clear error for a broken frame.
  auto s = RunProcess({VISA_BIN, "loss", "--in", "-"}, in.dump());
  EXPECT_EQ(s.exit_code, 0) << s.err;
  EXPECT_EQ(json::parse(s.out)["losses"], out["losses"]);
  in["boxes"][0]["class"] = "ufo";
  std::ofstream(dir + "/bad.json") << in.dump();
  auto bad = RunProcess({VISA_BIN, "loss", "--in", dir + "/bad.json"});
  EXPECT_EQ(bad.exit_code, 1);
  EXPECT_NE(bad.err.find("boxes[0].class"), std::string::npos) << bad.err;
  auto missing = RunProcess({VISA_BIN, "loss", "--in", dir + "/absent.json"});
  EXPECT_EQ(missing.exit_code, 1);
  EXPECT_NE(missing.err.find("--in "), std::string::npos);
  EXPECT_EQ(RunProcess({VISA_BIN, "loss"}).exit_code, 2);  // --in is required
}

TEST(TrainerCliTest, EvalOnTheRealOcc3dLabelAndAnAlteredPrediction) {
  std::string dir = MakeTempDir("visa_eval_e2e");
  fs::create_directories(dir + "/gt/scene-0001/tok");
  fs::create_directories(dir + "/pred/scene-0001/tok");
  fs::copy_file(visa::testing::TestDataPath("occ3d_sample/labels.npz"),
                dir + "/gt/scene-0001/tok/labels.npz");
  auto gt = visa::trainer::ReadOcc3dLabels(dir + "/gt/scene-0001/tok/labels.npz");
  ASSERT_TRUE(gt.ok());
  // The prediction calls every car voxel a truck (saved as a dense .npy).
  std::string sem(gt->semantics.begin(), gt->semantics.end());
  for (char& c : sem) c = c == 4 ? 10 : c;
  ASSERT_TRUE(visa::trainer::WriteNpyFile(dir + "/pred/scene-0001/tok/labels.npy", "|u1",
                                          {200, 200, 16}, sem)
                  .ok());
  auto r = RunProcess({VISA_BIN, "eval", "--pred", dir + "/pred", "--gt", dir + "/gt", "--protocol",
                       "occ3d", "--method", "cars-as-trucks", "--json", dir + "/m.json"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("cars-as-trucks"), std::string::npos) << r.out;
  json m = json::parse(visa::testing::ReadFile(dir + "/m.json"));
  EXPECT_EQ(m["frames"], 1);
  EXPECT_EQ(m["all"]["class_iou"]["car"], 0.0);
  EXPECT_EQ(m["all"]["class_iou"]["bus"], 100.0);
  EXPECT_EQ(m["all"]["iou"], 100.0);  // geometry unchanged
  // A ground-truth frame without prediction is an error unless skipped.
  fs::create_directories(dir + "/gt/scene-0001/tok2");
  fs::copy_file(visa::testing::TestDataPath("occ3d_sample/labels.npz"),
                dir + "/gt/scene-0001/tok2/labels.npz");
  auto miss = RunProcess(
      {VISA_BIN, "eval", "--pred", dir + "/pred", "--gt", dir + "/gt", "--protocol", "occ3d"});
  EXPECT_EQ(miss.exit_code, 1);
  EXPECT_NE(miss.err.find("tok2"), std::string::npos) << miss.err;
  auto skip = RunProcess({VISA_BIN, "eval", "--pred", dir + "/pred", "--gt", dir + "/gt",
                          "--protocol", "occ3d", "--allow-missing"});
  EXPECT_EQ(skip.exit_code, 0) << skip.err;
  EXPECT_EQ(RunProcess({VISA_BIN, "eval", "--pred", dir, "--gt", dir, "--protocol", "x"}).exit_code,
            2);
}

TEST(TrainerCliTest, EvalOfZeroFramesFailsSayingWhy) {
  std::string dir = MakeTempDir("visa_eval_zero");
  fs::create_directories(dir + "/gt/scene-0001/tok");
  fs::create_directories(dir + "/pred");
  fs::copy_file(visa::testing::TestDataPath("occ3d_sample/labels.npz"),
                dir + "/gt/scene-0001/tok/labels.npz");
  auto r = RunProcess({VISA_BIN, "eval", "--pred", dir + "/pred", "--gt", dir + "/gt", "--protocol",
                       "occ3d", "--allow-missing"});
  EXPECT_EQ(r.exit_code, 1) << r.out;
  EXPECT_NE(r.err.find("evaluated 0 frames"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("scene-0001/tok/labels.npz"), std::string::npos) << r.err;
}

// The example of docs/loss_input.md, run as the page says, gives the losses the page shows.
TEST(TrainerCliTest, LossInputDocExampleGivesTheLossesItShows) {
  const char* src = std::getenv("VISA_SOURCE_DIR");
  ASSERT_NE(src, nullptr) << "VISA_SOURCE_DIR is not set (run through ctest)";
  const std::string doc = visa::testing::ReadFile(std::string(src) + "/docs/loss_input.md");
  const size_t in_at = doc.find("```json\n{\n  \"scene_token\"");
  ASSERT_NE(in_at, std::string::npos);
  const size_t in_end = doc.find("```", in_at + 7);
  const std::string input = doc.substr(in_at + 8, in_end - in_at - 8);
  std::smatch m;
  const std::regex shown(
      R"re(\{"losses": \{"tax": ([0-9.]+), "attr": ([0-9.]+), "graph": ([0-9.]+), "total": ([0-9.]+)\})re");
  ASSERT_TRUE(std::regex_search(doc, m, shown)) << "no losses line in the Output section";
  std::string dir = MakeTempDir("visa_loss_doc");
  std::ofstream(dir + "/frame.json") << input;
  auto r = RunProcess({VISA_BIN, "loss", "--in", dir + "/frame.json"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(r.err, "") << "no warning for the doc's example";
  json out = json::parse(r.out);
  const char* names[] = {"tax", "attr", "graph", "total"};
  for (int i = 0; i < 4; ++i) {
    const std::string printed = m[i + 1].str();
    const size_t dot = printed.find('.');
    const int digits = dot == std::string::npos ? 0 : static_cast<int>(printed.size() - dot - 1);
    const double got = out["losses"][names[i]].get<double>();
    EXPECT_GT(got, 0) << names[i];
    EXPECT_NEAR(got, std::stod(printed), 0.5 * std::pow(10.0, -digits) + 1e-12) << names[i];
  }
  for (const auto& b : out["boxes"]) EXPECT_TRUE(b["not_used"].empty()) << b.dump();
}

}  // namespace

// The whole chain through the CLI, as `visa demo` runs it: generated dataset, `visa extract`,
// the simulator, `visa serve` with tokens, `visa submit`, `visa progress`, `visa stats`,
// `visa gallery`, `visa export` and the trainer demo. The stats are checked against a direct
// count over the export, and the gallery page against the files it names.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include "core/record_json.h"
#include "tests/tooling/html_check.h"
#include "tests/tooling/subprocess.h"

namespace {

using visa::testing::RunProcess;

TEST(DemoTest, WholeChainRunsAndItsFiguresAgreeWithTheExport) {
  std::string dir = visa::testing::MakeTempDir("demo");
  auto r = RunProcess({VISA_BIN, "demo", "--out", dir, "--scenes", "3", "--samples-per-scene", "5",
                       "--objects-per-scene", "10"});
  ASSERT_EQ(r.exit_code, 0) << r.out << r.err;
  EXPECT_NE(r.out.find(". Where everything is"), std::string::npos);
  // Each of the 9 steps says how long it took, and the run its total.
  size_t took = 0;
  for (size_t at = r.out.find("  took "); at != std::string::npos;
       at = r.out.find("  took ", at + 1)) {
    ++took;
  }
  EXPECT_EQ(took, 9u) << r.out;
  EXPECT_NE(r.out.find("Done in "), std::string::npos) << r.out;
  // Finished bars and figures show the overall rate, never an idle queue's "0.0/s ETA ?".
  for (const char* idle : {" 0.0/s", "=0.0/s", "ETA ?"}) {
    EXPECT_EQ(r.out.find(idle), std::string::npos) << idle << " in:\n" << r.out;
    EXPECT_EQ(r.err.find(idle), std::string::npos) << idle << " in:\n" << r.err;
  }

  // Every crop of the manifest has exactly one audit.
  size_t crops = 0;
  std::ifstream manifest(dir + "/crops/manifest.jsonl");
  for (std::string line; std::getline(manifest, line);) crops += !line.empty();
  ASSERT_GT(crops, 10u);
  std::vector<visa::AuditRecord> audits;
  std::ifstream exported(dir + "/audits.jsonl");
  for (std::string line; std::getline(exported, line);) {
    auto a = visa::AuditRecordFromJsonLine(line);
    ASSERT_TRUE(a.ok()) << a.status().ToString();
    audits.push_back(*a);
  }
  EXPECT_EQ(audits.size(), crops);

  // visa stats --json against a direct count over the export.
  auto s = RunProcess({VISA_BIN, "stats", "--bank", dir + "/bank", "--json"});
  ASSERT_EQ(s.exit_code, 0) << s.err;
  nlohmann::json j = nlohmann::json::parse(s.out);
  int64_t evaluated = 0, agree = 0, parse_valid = 0, clear = 0, with_vis = 0;
  for (const auto& a : audits) {
    parse_valid +=
        a.status == visa::AuditStatus::kValid || a.status == visa::AuditStatus::kRepaired;
    if (!a.crop.annotation_class) continue;
    ++evaluated;
    agree += a.audit.cls == a.crop.annotation_class;
    if (a.audit.visibility) {
      ++with_vis;
      clear += *a.audit.visibility == visa::Visibility::kClear;
    }
  }
  EXPECT_EQ(j["diagnostics"]["audited_instances"].get<int64_t>(),
            static_cast<int64_t>(audits.size()));
  EXPECT_EQ(j["diagnostics"]["evaluated_audits"].get<int64_t>(), evaluated);
  EXPECT_NEAR(j["diagnostics"]["closed_set_agreement"].get<double>(),
              static_cast<double>(agree) / evaluated, 1e-9);
  EXPECT_EQ(j["diagnostics"]["parse_valid"].get<int64_t>(), parse_valid);
  EXPECT_NEAR(j["by_visibility"]["clear"]["share"].get<double>(),
              static_cast<double>(clear) / with_vis, 1e-9);
  EXPECT_EQ(j["generation_cost"]["runs"].get<int64_t>(), 1);

  // The gallery is well formed and every image it names decodes.
  auto check = visa::testing::CheckHtml(visa::testing::ReadFile(dir + "/gallery/index.html"));
  ASSERT_TRUE(check.well_formed) << check.error;
  ASSERT_GE(check.img_srcs.size(), 3u);
  for (const std::string& src : check.img_srcs) {
    EXPECT_FALSE(cv::imread(dir + "/gallery/" + src).empty()) << src;
  }
  // The trainer demo printed both metric tables, under OccWorld's protocol for its Occ3D grid,
  // and `visa report` the two rows of the paper's table with their difference.
  EXPECT_NE(r.out.find("head + VISA"), std::string::npos);
  EXPECT_NE(r.out.find("protocol occworld"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("| head + VISA | 1 |"), std::string::npos) << r.out;
  EXPECT_TRUE(std::filesystem::exists(dir + "/eval/head_visa.json"));

  // The tracked path: every crop keyed by its track and audited once, and the training epoch
  // on the tracked boxes used some of those audits.
  size_t tracked = 0;
  std::ifstream tm(dir + "/tracked/crops/manifest.jsonl");
  for (std::string line; std::getline(tm, line);) {
    if (line.empty()) continue;
    ++tracked;
    EXPECT_NE(line.find("\"audit_key\":\"track-"), std::string::npos) << line;
  }
  EXPECT_GT(tracked, 10u);
  size_t tracked_audits = 0;
  std::ifstream te(dir + "/tracked/audits.jsonl");
  for (std::string line; std::getline(te, line);) tracked_audits += !line.empty();
  EXPECT_EQ(tracked_audits, tracked);
  // ... and the VISA losses ran on the tracked boxes with those audits (L_VISA > 0).
  const size_t step9 = r.out.find("without annotations");
  ASSERT_NE(step9, std::string::npos) << r.out;
  const size_t l_visa = r.out.find("L_VISA ", step9);
  ASSERT_NE(l_visa, std::string::npos) << r.out.substr(step9);
  EXPECT_GT(std::stod(r.out.substr(l_visa + 7, 16)), 0.0) << r.out.substr(l_visa, 40);
  std::filesystem::remove_all(dir);
}

}  // namespace

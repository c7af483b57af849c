#include "report/run_report.h"

#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <sstream>

namespace visa::trainer {
namespace {

using nlohmann::json;

json Metrics(double iou, double miou, double obj, double rare, double car) {
  return {{"iou", iou},
          {"miou", miou},
          {"object_miou", obj},
          {"rare_miou", rare},
          {"class_iou", {{"bus", nullptr}, {"car", car}}},
          {"voxels", 100}};
}

// A hand-made `visa eval --json` file over classes bus (3) and car (4).
json RunJson(const std::string& method, const std::string& run, double miou, double near_obj,
             double car) {
  json j = {
      {"method", method},
      {"run", run},
      {"protocol", "occ3d"},
      {"spec",
       {{"classes", {3, 4}}, {"mask", "camera"}, {"ignore_gt_noise", false}, {"absent", "skip"}}},
      {"frames", 10},
      {"all", Metrics(30, miou, 20, 10, car)},
      {"near_20m", Metrics(40, 35, near_obj, 12, car)}};
  return j;
}

std::vector<report::RunFigures> ThreeAndThree() {
  std::vector<report::RunFigures> runs;
  // Baseline mIoU 19, 19.5, 18.5 (mean 19, std 0.5); VISA 20, 20.5, 19.5 (mean 20, std 0.5).
  const double base[3] = {19, 19.5, 18.5}, visa[3] = {20, 20.5, 19.5};
  for (int i = 0; i < 3; ++i) {
    runs.push_back(
        *report::RunFromJson(RunJson("OccWorld", "s" + std::to_string(i), base[i], 10 + i, 40),
                             "b" + std::to_string(i) + ".json"));
  }
  for (int i = 0; i < 3; ++i) {
    runs.push_back(
        *report::RunFromJson(RunJson("OccWorld + VISA", "s" + std::to_string(i), visa[i], 12, 42),
                             "v" + std::to_string(i) + ".json"));
  }
  return runs;
}

TEST(RunReportTest, MeanSampleStdAndDeltaAgainstTheBaseline) {
  StatusOr<report::Report> r = report::BuildReport(ThreeAndThree(), "");
  ASSERT_TRUE(r.ok()) << r.status().message();
  ASSERT_EQ(r->rows.size(), 2u);
  EXPECT_EQ(r->baseline, "OccWorld");
  const report::MethodRow& b = r->rows[0];
  const report::MethodRow& v = r->rows[1];
  EXPECT_EQ(b.runs.size(), 3u);
  EXPECT_NEAR(b.headline[1].mean, 19.0, 1e-12);
  EXPECT_NEAR(b.headline[1].std, 0.5, 1e-12);  // sample std: sqrt((0 + .25 + .25) / 2)
  EXPECT_NEAR(v.headline[1].mean, 20.0, 1e-12);
  EXPECT_NEAR(v.delta[1], 1.0, 1e-12);
  EXPECT_TRUE(std::isnan(b.delta[1]));
  // Near-field object mIoU 10, 11, 12: mean 11, std 1.
  EXPECT_NEAR(b.headline[4].mean, 11.0, 1e-12);
  EXPECT_NEAR(b.headline[4].std, 1.0, 1e-12);
  EXPECT_NEAR(v.delta[4], 1.0, 1e-12);
  // Classes in label order, bus null everywhere: no runs behind it.
  EXPECT_EQ(r->classes, (std::vector<std::string>{"bus", "car"}));
  EXPECT_EQ(b.class_iou[0].n, 0);
  EXPECT_NEAR(v.class_iou[1].mean, 42.0, 1e-12);
  EXPECT_NEAR(v.class_iou[1].std, 0.0, 1e-12);

  std::string md = report::FormatReport(*r, report::ReportFormat::kMarkdown);
  EXPECT_NE(md.find("| OccWorld + VISA | 3 | 30.00 ± 0.00 | 20.00 ± 0.50 |"), std::string::npos)
      << md;
  EXPECT_NE(md.find("+1.00"), std::string::npos);
  std::string csv = report::FormatReport(*r, report::ReportFormat::kCsv);
  EXPECT_NE(csv.find("main,OccWorld,mIoU,3,19.0000,0.5000,\n"), std::string::npos) << csv;
  EXPECT_NE(csv.find("main,OccWorld + VISA,mIoU,3,20.0000,0.5000,1.0000\n"), std::string::npos);
  EXPECT_NE(csv.find("per_class,OccWorld,bus,0,,,\n"), std::string::npos);
}

// The caption names the evaluation spec in words, not as the JSON the runs carry.
TEST(RunReportTest, TheCaptionSaysTheSpecInWords) {
  StatusOr<report::Report> r = report::BuildReport(ThreeAndThree(), "");
  ASSERT_TRUE(r.ok()) << r.status().message();
  const std::string md = report::FormatReport(*r, report::ReportFormat::kMarkdown);
  const std::string caption = md.substr(0, md.find('\n'));
  EXPECT_EQ(caption.rfind("Protocol occ3d (classes bus, car; absent skip; ignore_gt_noise false; "
                          "mask camera); mean",
                          0),
            0u)
      << caption;
  EXPECT_EQ(caption.find_first_of("{\"["), std::string::npos) << caption;
  std::vector<report::RunFigures> runs = ThreeAndThree();
  nlohmann::json other = RunJson("X", "1", 20, 1, 2);
  other["spec"]["mask"] = "none";
  runs.push_back(*report::RunFromJson(other, "x.json"));
  const std::string why = report::BuildReport(runs, "").status().message();
  EXPECT_NE(why.find("x.json: evaluated under protocol occ3d (classes bus, car; absent skip; "
                     "ignore_gt_noise false; mask none), but b0.json under occ3d (classes bus, "
                     "car; absent skip; ignore_gt_noise false; mask camera)"),
            std::string::npos)
      << why;
}

TEST(RunReportTest, LatexEscapesNamesAndUsesPlainTabular) {
  std::vector<report::RunFigures> runs = {
      *report::RunFromJson(RunJson("Ours_v2 & 50%", "1", 20, 1, 2), "a.json")};
  StatusOr<report::Report> r = report::BuildReport(runs, "");
  ASSERT_TRUE(r.ok());
  std::string tex = report::FormatReport(*r, report::ReportFormat::kLatex);
  EXPECT_NE(tex.find("Ours\\_v2 \\& 50\\%"), std::string::npos) << tex;
  EXPECT_NE(tex.find("\\begin{tabular}{lrrrrrrrrrrr}"), std::string::npos) << tex;
  EXPECT_NE(tex.find("$\\Delta$ mIoU"), std::string::npos);
  EXPECT_EQ(tex.find("±"), std::string::npos);          // one run: no deviation at all
  EXPECT_EQ(tex.find("\\toprule"), std::string::npos);  // no booktabs needed
}

TEST(RunReportTest, RolloutTableFromRunsThatAllHaveTheHorizons) {
  json a = RunJson("A", "1", 20, 1, 2), b = RunJson("A", "2", 22, 1, 2);
  a["rollout"] = {
      {{"horizon", 1}, {"all", Metrics(30, 18, 1, 1, 2)}, {"near_20m", Metrics(1, 1, 1, 1, 2)}},
      {{"horizon", 2}, {"all", Metrics(28, 16, 1, 1, 2)}, {"near_20m", Metrics(1, 1, 1, 1, 2)}}};
  b["rollout"] = {
      {{"horizon", 1}, {"all", Metrics(30, 20, 1, 1, 2)}, {"near_20m", Metrics(1, 1, 1, 1, 2)}}};
  StatusOr<report::Report> r =
      report::BuildReport({*report::RunFromJson(a, "a"), *report::RunFromJson(b, "b")}, "");
  ASSERT_TRUE(r.ok());
  EXPECT_EQ(r->horizons, std::vector<int>{1});  // +2 only in one run
  EXPECT_NEAR(r->rows[0].rollout[0][1].mean, 19.0, 1e-12);
  std::string md = report::FormatReport(*r, report::ReportFormat::kMarkdown);
  EXPECT_NE(md.find("| 0.5 s | A | 30.00 ± 0.00 | 19.00 ± 1.41 |"), std::string::npos) << md;
}

TEST(RunReportTest, RefusesWhatCannotShareATable) {
  json other = RunJson("B", "1", 20, 1, 2);
  other["protocol"] = "occworld";
  StatusOr<report::Report> mixed =
      report::BuildReport({*report::RunFromJson(RunJson("A", "1", 20, 1, 2), "a.json"),
                           *report::RunFromJson(other, "b.json")},
                          "");
  EXPECT_EQ(mixed.status().code(), StatusCode::kInvalidArgument);
  EXPECT_NE(mixed.status().message().find("b.json"), std::string::npos);
  StatusOr<report::Report> twice =
      report::BuildReport({*report::RunFromJson(RunJson("A", "1", 20, 1, 2), "a.json"),
                           *report::RunFromJson(RunJson("A", "1", 21, 1, 2), "c.json")},
                          "");
  EXPECT_NE(twice.status().message().find("given twice"), std::string::npos);
  StatusOr<report::Report> base =
      report::BuildReport({*report::RunFromJson(RunJson("A", "1", 20, 1, 2), "a.json")}, "Z");
  EXPECT_NE(base.status().message().find("'A'"), std::string::npos);
  EXPECT_EQ(report::RunFromJson(json{{"method", "x"}}, "x.json").status().code(),
            StatusCode::kInvalidArgument);
  json bad = RunJson("A", "1", 20, 1, 2);
  bad["all"]["miou"] = "high";
  EXPECT_NE(report::RunFromJson(bad, "d.json").status().message().find("all.miou"),
            std::string::npos);
}

// Figures no evaluation gives (IoU 1e9 and mIoU -50 were printed as they were).
TEST(RunReportTest, PercentagesOutsideZeroToHundredAreRefusedNamingTheFileAndField) {
  auto refusal = [](const std::function<void(json&)>& spoil) {
    json j = RunJson("A", "1", 20, 1, 2);
    spoil(j);
    StatusOr<report::RunFigures> r = report::RunFromJson(j, "runs/a.json");
    return r.ok() ? std::string("accepted") : r.status().message();
  };
  std::string m = refusal([](json& j) { j["all"]["iou"] = 1e9; });
  EXPECT_NE(m.find("runs/a.json: all.iou: 1000000000.0 is outside [0, 100]"), std::string::npos)
      << m;
  m = refusal([](json& j) { j["all"]["miou"] = -50; });
  EXPECT_NE(m.find("runs/a.json: all.miou: -50 is outside [0, 100]"), std::string::npos) << m;
  m = refusal([](json& j) { j["all"]["class_iou"]["car"] = 100.5; });
  EXPECT_NE(m.find("all.class_iou.car: 100.5 is outside"), std::string::npos) << m;
  m = refusal([](json& j) { j["near_20m"]["object_miou"] = -0.01; });
  EXPECT_NE(m.find("near_20m.object_miou: -0.01 is outside"), std::string::npos) << m;
  m = refusal([](json& j) {
    j["rollout"] = {
        {{"horizon", 1}, {"all", Metrics(30, 18, 1, 1, 2)}, {"near_20m", Metrics(1, 1, 1, 1, 2)}}};
    j["rollout"][0]["all"]["rare_miou"] = 250;
  });
  EXPECT_NE(m.find("rollout[+1].all.rare_miou: 250 is outside"), std::string::npos) << m;
  // The bounds themselves are percentages.
  EXPECT_EQ(refusal([](json& j) {
              j["all"]["iou"] = 100;
              j["all"]["miou"] = 0;
            }),
            "accepted");
}

// The number of cells of a Markdown table row: its '|' that no backslash escapes, minus one.
int MarkdownCells(const std::string& row) {
  int bars = 0;
  for (size_t i = 0; i < row.size(); ++i) {
    if (row[i] == '\\') {
      ++i;
    } else if (row[i] == '|') {
      ++bars;
    }
  }
  return bars - 1;
}

// A method name holding '|', a backslash or line breaks split its row into more cells or rows.
TEST(RunReportTest, MethodNamesWithALineBreakOrAPipeKeepEveryTableWhole) {
  const std::string odd = "Ours | v2\\\n\nlarge";
  StatusOr<report::Report> r =
      report::BuildReport({*report::RunFromJson(RunJson(odd, "1", 20, 1, 2), "a.json"),
                           *report::RunFromJson(RunJson("Base", "1", 19, 1, 2), "b.json")},
                          "");
  ASSERT_TRUE(r.ok()) << r.status().message();
  const std::string md = report::FormatReport(*r, report::ReportFormat::kMarkdown);
  std::istringstream lines(md);
  std::string line;
  int header_cells = -1, rows = 0;
  while (std::getline(lines, line)) {
    if (line.empty() || line[0] != '|') {
      header_cells = -1;  // between tables
      continue;
    }
    if (header_cells < 0) header_cells = MarkdownCells(line);
    EXPECT_EQ(MarkdownCells(line), header_cells) << line << "\n" << md;
    ++rows;
  }
  EXPECT_EQ(rows, 2 * 4) << md;  // two tables of header, rule and two methods
  EXPECT_NE(md.find("| Ours \\| v2\\\\  large | 1 |"), std::string::npos) << md;

  const std::string tex = report::FormatReport(*r, report::ReportFormat::kLatex);
  EXPECT_NE(tex.find("Ours \\textbar{} v2\\textbackslash{}  large & 1 &"), std::string::npos)
      << tex;
  std::istringstream tex_lines(tex);
  bool in_table = false;
  while (std::getline(tex_lines, line)) {
    if (line.rfind("\\begin{tabular}", 0) == 0) in_table = true;
    if (line == "\\end{tabular}") in_table = false;
    if (in_table) {
      EXPECT_FALSE(line.empty()) << tex;
      EXPECT_TRUE(line.rfind("\\begin", 0) == 0 || line == "\\hline" ||
                  (line.size() > 3 && line.substr(line.size() - 3) == " \\\\"))
          << line << "\n"
          << tex;
    }
  }
}

// Integers of a run file that a cast would have wrapped: class 2^32 + 3 became class 3, a
// horizon 2^32 + 1 became horizon 1 (another row of the rollout table).
TEST(RunReportTest, IntegersThatWouldWrapAreRefused) {
  json cls = RunJson("A", "1", 20, 1, 2);
  cls["spec"]["classes"] = {(int64_t{1} << 32) + 3, 4};
  EXPECT_NE(report::RunFromJson(cls, "e.json").status().message().find("spec.classes"),
            std::string::npos);
  json ro = RunJson("A", "1", 20, 1, 2);
  ro["rollout"] = {{{"horizon", (int64_t{1} << 32) + 1},
                    {"all", Metrics(30, 20, 20, 10, 40)},
                    {"near_20m", Metrics(40, 35, 1, 12, 40)}}};
  EXPECT_NE(report::RunFromJson(ro, "f.json").status().message().find("horizon"),
            std::string::npos);
  ro["rollout"][0]["horizon"] = 2;
  EXPECT_TRUE(report::RunFromJson(ro, "f.json").ok());
}

TEST(RunReportTest, ForecastRunsTabulateTheirHorizonsAndOccWorldsSummary) {
  std::vector<report::RunFigures> runs;
  for (int seed = 1; seed <= 2; ++seed) {
    json j = RunJson("OccWorld", std::to_string(seed), 0, 0, 0);
    j["all"] = nullptr;
    j["near_20m"] = nullptr;
    j["forecast"] = json::array();
    for (int k = 1; k <= 6; ++k) {
      json h = {{"horizon", k},
                {"seconds", 0.5 * k},
                {"frames", 4},
                {"all", Metrics(40 - k, 20 - k + seed, 10, 5, 30)},
                {"near_20m", Metrics(1, 1, 1, 1, 1)}};
      j["forecast"].push_back(h);
    }
    j["forecast_summary"] = {
        {"iou", 36.0}, {"miou", 16.0 + seed}, {"object_miou", 10.0}, {"rare_miou", 5.0}};
    StatusOr<report::RunFigures> r = report::RunFromJson(j, "f" + std::to_string(seed) + ".json");
    ASSERT_TRUE(r.ok()) << r.status().message();
    EXPECT_FALSE(r->has_all);
    runs.push_back(*r);
  }
  StatusOr<report::Report> rep = report::BuildReport(runs, "");
  ASSERT_TRUE(rep.ok()) << rep.status().message();
  EXPECT_EQ(rep->forecast_horizons.size(), 6u);
  EXPECT_DOUBLE_EQ(rep->rows[0].forecast[1][1].mean, 19.5);  // +2: 19 and 20
  EXPECT_DOUBLE_EQ(rep->rows[0].summary[1].mean, 17.5);
  std::string md = report::FormatReport(*rep, report::ReportFormat::kMarkdown);
  EXPECT_NE(md.find("| mean 1-3 s | OccWorld | 36.00 ± 0.00 | 17.50 ± 0.71 |"), std::string::npos)
      << md;
  EXPECT_EQ(md.find("Main results"), std::string::npos) << md;
  EXPECT_NE(report::FormatReport(*rep, report::ReportFormat::kCsv).find("forecast_mean_1_3s"),
            std::string::npos);
  // A per-frame run does not share a report with forecast runs.
  runs.push_back(*report::RunFromJson(RunJson("OccWorld", "9", 1, 1, 1), "p.json"));
  StatusOr<report::Report> mixed = report::BuildReport(runs, "");
  ASSERT_FALSE(mixed.ok());
  EXPECT_NE(mixed.status().message().find("p.json"), std::string::npos);
}

TEST(RunReportTest, AnOldSurroundOccFileNamesTheRenamedProtocol) {
  json j = RunJson("GaussianFormer", "1", 20, 10, 30);
  j["protocol"] = "surroundocc";  // an older visa eval: GaussianFormer's metric by that name
  StatusOr<report::RunFigures> r = report::RunFromJson(j, "old.json");
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("'gaussianformer'"), std::string::npos)
      << r.status().message();
  j["spec"]["geometry"] = "not_free";  // written by this version: SurroundOcc's own
  EXPECT_TRUE(report::RunFromJson(j, "new.json").ok());
  // A rollout horizon of 0 frames (null figures) reads as undefined.
  j["rollout"] = {{{"horizon", 9}, {"frames", 0}, {"all", nullptr}, {"near_20m", nullptr}}};
  r = report::RunFromJson(j, "new.json");
  ASSERT_TRUE(r.ok()) << r.status().message();
  EXPECT_TRUE(std::isnan(r->rollout[0].headline[1]));
}

}  // namespace
}  // namespace visa::trainer

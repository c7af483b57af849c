// `visa compare` through the real binary on two real banks: one painted manifest audited by two
// teachers (two simulator processes with other models, seeds and answer modes, one with invalid
// answers), the second over half the crops. Every figure of --json is checked against a count
// made here from the banks' `visa export` lines; the gallery's images come from the manifest.
// A manifest with two views per instance, re-audited in one bank only, is compared per audit key
// and --by-instance, each against its own export.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include "core/record_json.h"
#include "core/view_key.h"
#include "sim/painted_manifest.h"
#include "tests/tooling/html_check.h"
#include "tests/tooling/sim_process.h"
#include "tests/tooling/subprocess.h"

namespace {

namespace fs = std::filesystem;
using nlohmann::json;
using visa::AuditRecord;
using visa::testing::RunProcess;

constexpr int kCrops = 80;

class CompareE2eTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = visa::testing::MakeTempDir("compare_e2e");
    manifest_ = visa::sim::WritePaintedManifest(dir_ + "/crops", kCrops);
  }
  void TearDown() override {
    if (std::getenv("VISA_KEEP_COMPARE") == nullptr) fs::remove_all(dir_);  // kept: to look at
  }

  void Audit(const visa::testing::SimProcess& sim, const std::string& model,
             const std::string& bank, const std::string& shard, const std::string& bank_shards) {
    auto r = RunProcess({VISA_BIN, "audit", "--manifest", manifest_, "--vlm-endpoints",
                         sim.base_url(), "--vlm-model", model, "--bank", bank, "--shard", shard,
                         "--vlm-max-in-flight", "8", "--bank-shards", bank_shards});
    ASSERT_EQ(r.exit_code, 0) << r.err;
  }

  // audit_key -> record, from `visa export` (with all_views, `--all-views`: every view's audit;
  // else one chosen audit per instance, keyed by its instance key with by_instance).
  std::map<std::string, AuditRecord> Export(const std::string& bank, bool all_views = false,
                                            bool by_instance = false) {
    const std::string out = bank + (all_views ? ".all.jsonl" : ".jsonl");
    std::vector<std::string> argv = {VISA_BIN, "export", "--bank", bank, "--out", out};
    if (all_views) argv.push_back("--all-views");
    auto r = RunProcess(argv);
    EXPECT_EQ(r.exit_code, 0) << r.err;
    std::map<std::string, AuditRecord> audits;
    std::ifstream in(out);
    for (std::string line; std::getline(in, line);) {
      auto rec = visa::AuditRecordFromJsonLine(line);
      EXPECT_TRUE(rec.ok()) << rec.status().ToString();
      if (!rec.ok()) continue;
      const std::string key =
          by_instance ? std::string(visa::InstanceKeyOfKey(rec->key())) : rec->key();
      EXPECT_EQ(audits.count(key), 0u) << key << " exported twice";
      audits[key] = *rec;
    }
    return audits;
  }

  std::string dir_, manifest_;
};

bool Classified(const AuditRecord& r) {
  return (r.status == visa::AuditStatus::kValid || r.status == visa::AuditStatus::kRepaired) &&
         r.audit.cls.has_value();
}

TEST_F(CompareE2eTest, FiguresMatchACountOverBothExportsAndTheGalleryShowsTheDisagreements) {
  auto sim_a = visa::testing::SimProcess::Start(VISA_SIM_BIN, {"--model", "teacher-a"}, 5);
  ASSERT_TRUE(sim_a.ok()) << sim_a.error();
  auto sim_b = visa::testing::SimProcess::Start(
      VISA_SIM_BIN, {"--model", "teacher-b", "--answer-mode", "hash", "--rate-invalid-json", "0.3"},
      9);
  ASSERT_TRUE(sim_b.ok()) << sim_b.error();
  const std::string bank_a = dir_ + "/bank-a", bank_b = dir_ + "/bank-b";
  Audit(sim_a, "teacher-a", bank_a, "0/1", "2");
  Audit(sim_b, "teacher-b", bank_b, "0/2", "3");  // half the crops
  std::map<std::string, AuditRecord> as = Export(bank_a), bs = Export(bank_b);
  ASSERT_EQ(as.size(), static_cast<size_t>(kCrops));
  ASSERT_GT(bs.size(), 10u);
  ASSERT_LT(bs.size(), as.size());

  // The figures, counted here.
  int64_t both = 0, both_cls = 0, agree = 0, only_a_cls = 0, only_b_cls = 0, neither = 0;
  int64_t b_invalid = 0, a_top1 = 0, a_evaluated = 0;
  std::array<int64_t, 5> a_bin{}, a_bin_agree{};
  std::map<std::string, std::pair<int64_t, int64_t>> by_class;  // annotation -> compared, agree
  std::vector<std::string> disagreeing;
  int64_t attr_n = 0;
  double jaccard = 0;
  for (const auto& [key, a] : as) {
    auto it = bs.find(key);
    if (it == bs.end()) continue;
    const AuditRecord& b = it->second;
    ++both;
    b_invalid += b.status == visa::AuditStatus::kInvalid;
    if (a.crop.annotation_class) {
      ++a_evaluated;
      a_top1 += a.audit.cls == a.crop.annotation_class;
      if (a.audit.reliability) {
        const double rel = *a.audit.reliability;  // Table 8's bins, written out
        const int bin = rel < 0.2 ? 0 : rel < 0.4 ? 1 : rel < 0.6 ? 2 : rel < 0.8 ? 3 : 4;
        ++a_bin[bin];
        a_bin_agree[bin] += a.audit.cls == a.crop.annotation_class;
      }
    }
    if (Classified(a) && Classified(b)) {
      ++both_cls;
      const bool same = *a.audit.cls == *b.audit.cls;
      agree += same;
      if (!same) disagreeing.push_back(key);
      if (a.crop.annotation_class) {
        auto& cell = by_class[std::string(visa::ObjectClassName(*a.crop.annotation_class))];
        ++cell.first;
        cell.second += same;
      }
      if (a.audit.attributes && b.audit.attributes) {
        ++attr_n;
        int inter = 0, uni = 0;
        for (int k = 0; k < visa::kNumAttributes; ++k) {
          inter += (*a.audit.attributes)[k] && (*b.audit.attributes)[k];
          uni += (*a.audit.attributes)[k] || (*b.audit.attributes)[k];
        }
        jaccard += uni ? static_cast<double>(inter) / uni : 1.0;
      }
    } else if (Classified(a)) {
      ++only_a_cls;
    } else if (Classified(b)) {
      ++only_b_cls;
    } else {
      ++neither;
    }
  }
  ASSERT_EQ(both, static_cast<int64_t>(bs.size()));
  ASSERT_GT(b_invalid, 0) << "teacher B gave no invalid answer: the test proves less";
  ASSERT_FALSE(disagreeing.empty()) << "the teachers agree everywhere: the test proves less";

  auto r = RunProcess({VISA_BIN, "compare", bank_a, bank_b, "--json"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  json j = json::parse(r.out);
  EXPECT_EQ(j["a"]["audits"], kCrops);
  EXPECT_EQ(j["b"]["audits"], bs.size());
  EXPECT_EQ(j["a"]["audit_teachers"][0]["model"], "teacher-a");
  EXPECT_EQ(j["b"]["audit_teachers"][0]["model"], "teacher-b");
  EXPECT_EQ(j["b"]["runs"][0]["model"], "teacher-b");
  EXPECT_EQ(j["b"]["runs"][0]["runs"], 1);
  EXPECT_EQ(j["keys"]["in_both"], both);
  EXPECT_EQ(j["keys"]["only_in_a"], kCrops - both);
  EXPECT_EQ(j["keys"]["only_in_b"], 0);
  EXPECT_EQ(j["classified"]["both"], both_cls);
  EXPECT_EQ(j["classified"]["only_a"], only_a_cls);
  EXPECT_EQ(j["classified"]["only_b"], only_b_cls);
  EXPECT_EQ(j["classified"]["neither"], neither);
  EXPECT_EQ(j["class_agreement"]["overall"]["compared"], both_cls);
  EXPECT_EQ(j["class_agreement"]["overall"]["agree"], agree);
  for (const auto& [name, cell] : by_class) {
    EXPECT_EQ(j["class_agreement"]["by_annotation_class"][name]["compared"], cell.first) << name;
    EXPECT_EQ(j["class_agreement"]["by_annotation_class"][name]["agree"], cell.second) << name;
  }
  EXPECT_EQ(j["a"]["vs_annotation"]["diagnostics"]["overall"]["audits"], a_evaluated);
  EXPECT_NEAR(j["a"]["vs_annotation"]["diagnostics"]["overall"]["top1_agreement"].get<double>(),
              static_cast<double>(a_top1) / a_evaluated, 1e-12);
  for (int k = 0; k < 5; ++k) {
    EXPECT_EQ(j["a"]["vs_annotation"]["by_reliability"][k]["audits"], a_bin[k]) << k;
    if (a_bin[k] > 0) {
      EXPECT_NEAR(j["a"]["vs_annotation"]["by_reliability"][k]["top1_agreement"].get<double>(),
                  static_cast<double>(a_bin_agree[k]) / a_bin[k], 1e-12);
    }
  }
  EXPECT_EQ(j["b"]["vs_annotation"]["by_status"]["invalid"], b_invalid);
  EXPECT_EQ(j["attributes"]["compared"], attr_n);
  if (attr_n > 0) {
    EXPECT_NEAR(j["attributes"]["mean_jaccard"].get<double>(), jaccard / attr_n, 1e-12);
  }
  EXPECT_EQ(j["disagreements"]["total"], disagreeing.size());
  ASSERT_EQ(j["disagreements"]["listed"].size(), disagreeing.size());
  for (size_t k = 0; k < disagreeing.size(); ++k) {
    const json& d = j["disagreements"]["listed"][k];
    EXPECT_EQ(d["key"], disagreeing[k]);
    EXPECT_EQ(d["a"]["class"], visa::ObjectClassName(*as[disagreeing[k]].audit.cls));
    EXPECT_EQ(d["b"]["class"], visa::ObjectClassName(*bs[disagreeing[k]].audit.cls));
  }

  // Text: readable, with the same figures.
  auto text = RunProcess({VISA_BIN, "compare", bank_a, bank_b});
  ASSERT_EQ(text.exit_code, 0) << text.err;
  EXPECT_NE(text.out.find("teacher-a, prompt"), std::string::npos) << text.out;
  EXPECT_NE(text.out.find("(" + std::to_string(agree) + " / " + std::to_string(both_cls) + ")"),
            std::string::npos)
      << text.out;
  EXPECT_NE(text.out.find("paper Table 8"), std::string::npos);
  EXPECT_EQ(text.out.find("note: both banks record the same teachers"), std::string::npos);
  EXPECT_NE(text.out.find(disagreeing[0]), std::string::npos);

  // The gallery: one row per disagreement, each with its crop from the manifest's directory.
  const std::string gallery = dir_ + "/gallery";
  auto g = RunProcess(
      {VISA_BIN, "compare", bank_a, bank_b, "--gallery", gallery, "--crops", dir_ + "/crops"});
  ASSERT_EQ(g.exit_code, 0) << g.err;
  const std::string html = visa::testing::ReadFile(gallery + "/index.html");
  visa::testing::HtmlCheck check = visa::testing::CheckHtml(html);
  ASSERT_TRUE(check.well_formed) << check.error;
  EXPECT_EQ(check.img_srcs.size(), disagreeing.size());
  for (const std::string& src : check.img_srcs) {
    EXPECT_FALSE(cv::imread(gallery + "/" + src).empty()) << src;
  }
  for (const std::string& key : disagreeing) EXPECT_NE(html.find(key), std::string::npos);
  // Without --crops: the page and stderr say there are no images, and how to get them.
  auto bare = RunProcess({VISA_BIN, "compare", bank_a, bank_b, "--gallery", dir_ + "/g2"});
  ASSERT_EQ(bare.exit_code, 0) << bare.err;
  EXPECT_NE(bare.err.find("no crop images"), std::string::npos) << bare.err;
  EXPECT_NE(visa::testing::ReadFile(dir_ + "/g2/index.html").find("No crop images"),
            std::string::npos);
}

// The pair figures of two exports matched on their map keys, counted here.
struct PairCount {
  int64_t in_both = 0, only_a = 0, only_b = 0, different_view = 0, both_cls = 0, agree = 0;
  std::vector<std::string> disagreeing;
};

PairCount CountPairs(const std::map<std::string, AuditRecord>& as,
                     const std::map<std::string, AuditRecord>& bs) {
  PairCount n;
  for (const auto& [key, a] : as) {
    auto it = bs.find(key);
    if (it == bs.end()) {
      ++n.only_a;
      continue;
    }
    const AuditRecord& b = it->second;
    ++n.in_both;
    n.different_view += a.key() != b.key();
    if (Classified(a) && Classified(b)) {
      ++n.both_cls;
      n.agree += *a.audit.cls == *b.audit.cls;
      if (*a.audit.cls != *b.audit.cls) n.disagreeing.push_back(key);
    }
  }
  for (const auto& [key, b] : bs) n.only_b += as.count(key) == 0;
  return n;
}

void ExpectFigures(const json& j, const std::map<std::string, AuditRecord>& as,
                   const std::map<std::string, AuditRecord>& bs) {
  const PairCount n = CountPairs(as, bs);
  EXPECT_EQ(j["a"]["audits"], as.size());
  EXPECT_EQ(j["b"]["audits"], bs.size());
  EXPECT_EQ(j["keys"]["in_both"], n.in_both);
  EXPECT_EQ(j["keys"]["only_in_a"], n.only_a);
  EXPECT_EQ(j["keys"]["only_in_b"], n.only_b);
  EXPECT_EQ(j["keys"]["different_view"], n.different_view);
  EXPECT_EQ(j["keys"]["different_crop"], 0);
  EXPECT_EQ(j["classified"]["both"], n.both_cls);
  EXPECT_EQ(j["class_agreement"]["overall"]["compared"], n.both_cls);
  EXPECT_EQ(j["class_agreement"]["overall"]["agree"], n.agree);
  EXPECT_EQ(j["disagreements"]["total"], n.disagreeing.size());
  ASSERT_EQ(j["disagreements"]["listed"].size(), n.disagreeing.size());
  for (size_t k = 0; k < n.disagreeing.size(); ++k) {
    const json& d = j["disagreements"]["listed"][k];
    EXPECT_EQ(d["key"], n.disagreeing[k]);
    EXPECT_EQ(d["a"]["audit_key"], as.at(n.disagreeing[k]).key());
    EXPECT_EQ(d["b"]["audit_key"], bs.at(n.disagreeing[k]).key());
  }
}

TEST_F(CompareE2eTest, ViewsCountApartPerAuditKeyAndOnceByInstance) {
  constexpr int kInstances = 24;
  // View 0 of every other instance dark, its view 1 lit: the simulator (a pixels-only judge)
  // finds view 1 more reliable there.
  visa::sim::WritePaintedViewsManifest(
      dir_ + "/views", kInstances, 2,
      [](int i, int k) {
        visa::sim::CropSpec s;
        s.cls = visa::ObjectClassAt(i % visa::kNumObjectClasses);
        s.seed = static_cast<uint64_t>(1000 * k + i);
        s.shade = i % 2 == 0 ? 0.7 : k == 0 ? 0.12 : 0.85;
        return s;
      },
      "instance-");
  const std::string manifest = dir_ + "/views/manifest.jsonl";
  auto sim_a = visa::testing::SimProcess::Start(VISA_SIM_BIN, {"--model", "teacher-a"}, 5);
  ASSERT_TRUE(sim_a.ok()) << sim_a.error();
  auto sim_b = visa::testing::SimProcess::Start(
      VISA_SIM_BIN, {"--model", "teacher-b", "--answer-mode", "hash"}, 9);
  ASSERT_TRUE(sim_b.ok()) << sim_b.error();
  const std::string bank_a = dir_ + "/views-a", bank_b = dir_ + "/views-b";
  // A audits both views of every instance (no reliability reaches 1) and chooses the more
  // reliable; B audits view 0 only (its views 1 stay held).
  auto ra = RunProcess({VISA_BIN, "audit", "--manifest", manifest, "--vlm-endpoints",
                        sim_a.base_url(), "--vlm-model", "teacher-a", "--bank", bank_a,
                        "--bank-shards", "2", "--reaudit-below", "1", "--reaudit-max-views", "2"});
  ASSERT_EQ(ra.exit_code, 0) << ra.err;
  auto rb =
      RunProcess({VISA_BIN, "audit", "--manifest", manifest, "--vlm-endpoints", sim_b.base_url(),
                  "--vlm-model", "teacher-b", "--bank", bank_b, "--bank-shards", "3"});
  ASSERT_EQ(rb.exit_code, 0) << rb.err;

  const auto a_keys = Export(bank_a, /*all_views=*/true), b_keys = Export(bank_b, true);
  const auto a_inst = Export(bank_a, false, /*by_instance=*/true),
             b_inst = Export(bank_b, false, true);
  ASSERT_EQ(a_keys.size(), 2u * kInstances);
  ASSERT_EQ(b_keys.size(), static_cast<size_t>(kInstances));
  ASSERT_EQ(a_inst.size(), static_cast<size_t>(kInstances));
  ASSERT_EQ(b_inst.size(), static_cast<size_t>(kInstances));
  const PairCount per_key = CountPairs(a_keys, b_keys), per_inst = CountPairs(a_inst, b_inst);
  ASSERT_GT(per_inst.different_view, 0) << "A chose view 0 everywhere: the test proves less";
  ASSERT_NE(per_key.in_both + per_key.only_a, per_inst.in_both + per_inst.only_a);
  ASSERT_NE(per_key.only_a, per_inst.only_a);  // A's views 1 are keys of their own

  auto keyed = RunProcess({VISA_BIN, "compare", bank_a, bank_b, "--json"});
  ASSERT_EQ(keyed.exit_code, 0) << keyed.err;
  const json jk = json::parse(keyed.out);
  EXPECT_EQ(jk["by_instance"], false);
  ExpectFigures(jk, a_keys, b_keys);

  auto by_inst = RunProcess({VISA_BIN, "compare", bank_a, bank_b, "--json", "--by-instance"});
  ASSERT_EQ(by_inst.exit_code, 0) << by_inst.err;
  const json ji = json::parse(by_inst.out);
  EXPECT_EQ(ji["by_instance"], true);
  ExpectFigures(ji, a_inst, b_inst);
  for (const json& k : ji["keys"]["different_view_examples"]) {
    EXPECT_EQ(a_inst.at(k.get<std::string>()).crop.view_rank, 1) << k;
  }

  auto text = RunProcess({VISA_BIN, "compare", bank_a, bank_b, "--by-instance"});
  ASSERT_EQ(text.exit_code, 0) << text.err;
  EXPECT_NE(text.out.find("Instances (each instance's chosen audit"), std::string::npos)
      << text.out;
  EXPECT_NE(text.out.find("different view"), std::string::npos) << text.out;
}

TEST_F(CompareE2eTest, BanksWithNoKeyInCommonAreAnErrorAndUsageErrorsSayWhatToGive) {
  auto sim = visa::testing::SimProcess::Start(VISA_SIM_BIN, {"--answer-mode", "hash"}, 3);
  ASSERT_TRUE(sim.ok()) << sim.error();
  const std::string left = dir_ + "/left", right = dir_ + "/right";
  Audit(sim, "Qwen/Qwen3-VL-8B-Instruct", left, "0/2", "1");
  Audit(sim, "Qwen/Qwen3-VL-8B-Instruct", right, "1/2", "1");
  auto r = RunProcess({VISA_BIN, "compare", left, right});
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_TRUE(r.out.empty()) << r.out;
  EXPECT_NE(r.err.find("no audit key is in both banks"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("same manifest"), std::string::npos) << r.err;

  auto one = RunProcess({VISA_BIN, "compare", left});
  EXPECT_EQ(one.exit_code, 2);
  EXPECT_NE(one.err.find("expected two bank directories"), std::string::npos) << one.err;
  auto missing = RunProcess({VISA_BIN, "compare", left, dir_ + "/nothing"});
  EXPECT_EQ(missing.exit_code, 1);
  EXPECT_NE(missing.err.find("bank B " + dir_ + "/nothing"), std::string::npos) << missing.err;
  auto crops_alone = RunProcess({VISA_BIN, "compare", left, right, "--crops", dir_ + "/crops"});
  EXPECT_EQ(crops_alone.exit_code, 2);
  EXPECT_NE(crops_alone.err.find("--gallery"), std::string::npos) << crops_alone.err;
  auto bad_max = RunProcess({VISA_BIN, "compare", left, right, "--max", "-1"});
  EXPECT_EQ(bad_max.exit_code, 2);
  EXPECT_NE(bad_max.err.find("--max"), std::string::npos) << bad_max.err;
  auto help = RunProcess({VISA_BIN, "--help"});
  EXPECT_NE(help.out.find("compare"), std::string::npos);
  // The usage line names the two banks as the text below it and the report call them.
  auto own_help = RunProcess({VISA_BIN, "compare", "--help"});
  EXPECT_EQ(own_help.exit_code, 0);
  EXPECT_EQ(own_help.out.rfind("Usage: visa compare [flags] A B\n", 0), 0u) << own_help.out;
  EXPECT_NE(own_help.out.find("\n  A, B: the two bank directories, A then B\n"), std::string::npos)
      << own_help.out;
}

}  // namespace

#include "report/compare.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <map>
#include <opencv2/imgcodecs.hpp>

#include "report/compare_gallery.h"
#include "storage/sample_records.h"
#include "storage/test_bank.h"
#include "tests/tooling/html_check.h"
#include "tests/tooling/subprocess.h"

namespace visa::report {
namespace {

using storage::SampleAudit;

constexpr uint64_t kSeed = 11;

// Teacher B's audit of the crop teacher A audited as `a`: another model whose class differs on
// every 5th object, that fails on every 9th, with its own reliabilities and one attribute
// flipped on every 3rd.
AuditRecord TeacherB(const AuditRecord& a, int64_t i) {
  AuditRecord b = a;
  b.model = "other/Teacher-B";
  b.prompt_version = "visa-audit-v2";
  if (i % 9 == 4) {
    b.status = AuditStatus::kFailed;
    b.audit = CanonicalAudit{};
    b.error = "gave up after 3 leases";
    return b;
  }
  if (b.status == AuditStatus::kInvalid) {  // A's answer did not parse; B's does
    b.status = AuditStatus::kValid;
    b.error.clear();
    b.audit = SampleAudit(b.crop, i).audit;
  }
  if (i % 5 == 0) b.audit.cls = ObjectClassAt((Index(*b.audit.cls) + 1) % kNumObjectClasses);
  b.audit.reliability = static_cast<double>(i % 10) / 10 + 0.05;
  if (i % 3 == 0 && b.audit.attributes) (*b.audit.attributes)[i % kNumAttributes] ^= true;
  return b;
}

bool Classified(const AuditRecord& r) {
  return (r.status == AuditStatus::kValid || r.status == AuditStatus::kRepaired) && r.audit.cls;
}

int Bin(double r) {  // Table 8's bins, written out
  if (r < 0.2) return 0;
  if (r < 0.4) return 1;
  if (r < 0.6) return 2;
  if (r < 0.8) return 3;
  return 4;
}

class CompareTest : public ::testing::Test {
 protected:
  void SetUp() override { dir_ = visa::testing::MakeTempDir("compare"); }
  void TearDown() override { std::filesystem::remove_all(dir_); }

  std::unique_ptr<storage::Bank> Make(const std::string& name, uint32_t shards,
                                      const std::vector<AuditRecord>& audits) {
    auto bank = storage::OpenTestBank(dir_ + "/" + name, shards);
    if (bank && !audits.empty()) {
      EXPECT_TRUE(bank->CommitAudits(audits).ok());
    }
    return bank;
  }

  std::string dir_;
};

// A holds objects [0, 600), B [40, 700) (more than one page of B, shards 3 and 2): every figure
// checked against a direct count over the two record lists.
TEST_F(CompareTest, CountsEveryFigureAsADirectCountDoes) {
  std::vector<AuditRecord> as, bs;
  for (int64_t i = 0; i < 700; ++i) {
    AuditRecord a = SampleAudit(kSeed, i);
    if (i < 600) as.push_back(a);
    if (i >= 40) bs.push_back(TeacherB(a, i));
  }
  auto bank_a = Make("a", 3, as);
  auto bank_b = Make("b", 2, bs);
  ASSERT_TRUE(bank_a && bank_b);
  CompareOptions o;
  o.max_listed = 1000;
  StatusOr<TeacherComparison> c = CompareBanks(*bank_a, *bank_b, o);
  ASSERT_TRUE(c.ok()) << c.status().ToString();

  std::map<std::string, const AuditRecord*> by_key_b;
  for (const AuditRecord& b : bs) by_key_b[b.key()] = &b;
  int64_t both = 0, both_cls = 0, agree = 0, a_only_cls = 0, b_only_cls = 0, neither = 0;
  int64_t attr_n = 0, all_equal = 0, disagree = 0;
  double jaccard = 0;
  std::array<int64_t, kNumReliabilityBins> bin_n{}, bin_agree{};
  std::array<int64_t, kNumObjectClasses> cls_n{}, cls_agree{};
  int64_t a_top1 = 0, a_evaluated = 0;
  for (const AuditRecord& a : as) {
    auto it = by_key_b.find(a.key());
    if (it == by_key_b.end()) continue;
    const AuditRecord& b = *it->second;
    ++both;
    if (b.audit.reliability && b.crop.annotation_class) {
      ++bin_n[Bin(*b.audit.reliability)];
      bin_agree[Bin(*b.audit.reliability)] += b.audit.cls == b.crop.annotation_class;
    }
    if (a.crop.annotation_class) {
      ++a_evaluated;
      a_top1 += a.audit.cls == a.crop.annotation_class;
    }
    if (Classified(a) && Classified(b)) {
      ++both_cls;
      agree += *a.audit.cls == *b.audit.cls;
      disagree += *a.audit.cls != *b.audit.cls;
      if (a.crop.annotation_class) {
        ++cls_n[Index(*a.crop.annotation_class)];
        cls_agree[Index(*a.crop.annotation_class)] += *a.audit.cls == *b.audit.cls;
      }
    } else if (Classified(a)) {
      ++a_only_cls;
    } else if (Classified(b)) {
      ++b_only_cls;
    } else {
      ++neither;
    }
    if (a.status != AuditStatus::kInvalid && a.status != AuditStatus::kFailed &&
        b.status != AuditStatus::kInvalid && b.status != AuditStatus::kFailed &&
        a.audit.attributes && b.audit.attributes) {
      ++attr_n;
      int inter = 0, uni = 0, eq = 0;
      for (int k = 0; k < kNumAttributes; ++k) {
        bool x = (*a.audit.attributes)[k], y = (*b.audit.attributes)[k];
        inter += x && y;
        uni += x || y;
        eq += x == y;
      }
      jaccard += uni ? double(inter) / uni : 1.0;
      all_equal += eq == kNumAttributes;
    }
  }
  EXPECT_EQ(both, 560);
  EXPECT_EQ(c->keys_in_both, both);
  EXPECT_EQ(c->only_in_a, 40);
  EXPECT_EQ(c->only_in_b, 100);
  EXPECT_EQ(c->a.audits, 600);
  EXPECT_EQ(c->b.audits, 660);
  EXPECT_EQ(c->different_crop, 0);
  EXPECT_EQ(c->same_crop, both);
  EXPECT_EQ(c->both_classified, both_cls);
  EXPECT_EQ(c->only_a_classified, a_only_cls);
  EXPECT_EQ(c->only_b_classified, b_only_cls);
  EXPECT_EQ(c->neither, neither);
  EXPECT_GT(b_only_cls, 0);  // A's invalid answers: counted apart, never as agreement
  EXPECT_GT(a_only_cls, 0);  // B's failures
  EXPECT_EQ(c->overall.compared, both_cls);
  EXPECT_EQ(c->overall.agree, agree);
  EXPECT_GT(disagree, 50);
  EXPECT_EQ(c->disagreements, disagree);
  EXPECT_EQ(static_cast<int64_t>(c->listed.size()), disagree);
  for (int k = 0; k < kNumObjectClasses; ++k) {
    EXPECT_EQ(c->by_annotation_class[k].compared, cls_n[k]) << k;
    EXPECT_EQ(c->by_annotation_class[k].agree, cls_agree[k]) << k;
  }
  for (int k = 0; k < kNumReliabilityBins; ++k) {
    EXPECT_EQ(c->b.vs_annotation.by_reliability[k].audits, bin_n[k]) << k;
    EXPECT_EQ(c->b.vs_annotation.by_reliability[k].top1_agree, bin_agree[k]) << k;
  }
  EXPECT_EQ(c->a.vs_annotation.overall.audits, a_evaluated);
  EXPECT_EQ(c->a.vs_annotation.overall.top1_agree, a_top1);
  EXPECT_EQ(c->attributes_compared, attr_n);
  EXPECT_EQ(c->attributes_all_equal, all_equal);
  EXPECT_NEAR(c->mean_jaccard(), jaccard / attr_n, 1e-12);
  int64_t matrix_sum = 0;
  for (const auto& row : c->class_matrix)
    for (int64_t v : row) matrix_sum += v;
  EXPECT_EQ(matrix_sum, both_cls);
  // The teachers, from the audits.
  ASSERT_EQ(c->a.audit_tags.size(), 1u);
  EXPECT_EQ(c->a.audit_tags[0], (TeacherTag{"Qwen/Qwen3-VL-8B-Instruct", "visa-audit-v1", 600}));
  ASSERT_EQ(c->b.audit_tags.size(), 1u);
  EXPECT_EQ(c->b.audit_tags[0], (TeacherTag{"other/Teacher-B", "visa-audit-v2", 660}));
  // The listed disagreements are in key order, and each one is one.
  for (size_t k = 0; k < c->listed.size(); ++k) {
    EXPECT_EQ(c->listed[k].a.key(), c->listed[k].b.key());
    EXPECT_NE(c->listed[k].a.audit.cls, c->listed[k].b.audit.cls);
    EXPECT_TRUE(c->listed[k].a.raw_response.empty() && c->listed[k].b.raw_response.empty());
    if (k > 0) {
      EXPECT_LT(c->listed[k - 1].a.key(), c->listed[k].a.key());
    }
  }
  // Swapping the banks swaps the sides.
  StatusOr<TeacherComparison> r = CompareBanks(*bank_b, *bank_a, o);
  ASSERT_TRUE(r.ok());
  EXPECT_EQ(r->only_in_a, 100);
  EXPECT_EQ(r->only_a_classified, b_only_cls);
  EXPECT_EQ(r->overall, c->overall);
}

TEST_F(CompareTest, ListsAtMostMaxListedButCountsEveryDisagreement) {
  std::vector<AuditRecord> as, bs;
  for (int64_t i = 0; i < 50; ++i) {
    as.push_back(SampleAudit(storage::SampleCrop(kSeed, i), i));
    bs.push_back(as.back());
    bs.back().audit.cls = ObjectClassAt((Index(*as.back().audit.cls) + 3) % kNumObjectClasses);
  }
  auto a = Make("a", 1, as);
  auto b = Make("b", 4, bs);
  CompareOptions o;
  o.max_listed = 7;
  StatusOr<TeacherComparison> c = CompareBanks(*a, *b, o);
  ASSERT_TRUE(c.ok()) << c.status().ToString();
  EXPECT_EQ(c->disagreements, 50);
  EXPECT_EQ(c->listed.size(), 7u);
  EXPECT_EQ(c->overall.agree, 0);
  nlohmann::json j = ComparisonToJson(*c);
  EXPECT_EQ(j["disagreements"]["total"], 50);
  EXPECT_EQ(j["disagreements"]["listed"].size(), 7u);
  EXPECT_TRUE(j["disagreements"]["truncated"].get<bool>());
  EXPECT_EQ(j["class_agreement"]["overall"]["rate"], 0.0);
  o.max_listed = -1;
  EXPECT_EQ(CompareBanks(*a, *b, o).status().code(), StatusCode::kInvalidArgument);
}

TEST_F(CompareTest, AKeyWithAnotherImageInEachBankIsLeftOutOfTheFigures) {
  std::vector<AuditRecord> as, bs;
  for (int64_t i = 0; i < 10; ++i) {
    as.push_back(SampleAudit(storage::SampleCrop(kSeed, i), i));
    bs.push_back(as.back());
    if (i < 3) bs.back().crop.image_hash = "00000000000000" + std::to_string(10 + i);
  }
  auto a = Make("a", 2, as);
  auto b = Make("b", 2, bs);
  StatusOr<TeacherComparison> c = CompareBanks(*a, *b, {});
  ASSERT_TRUE(c.ok()) << c.status().ToString();
  EXPECT_EQ(c->keys_in_both, 10);
  EXPECT_EQ(c->different_crop, 3);
  EXPECT_EQ(c->different_crop_examples.size(), 3u);
  EXPECT_EQ(c->same_crop, 7);
  EXPECT_EQ(c->both_classified, 7);
  EXPECT_EQ(c->overall.agree, 7);
  EXPECT_EQ(c->a.vs_annotation.audited_instances, 7);
  EXPECT_NE(FormatComparison(*c).find("another image in each bank: left out below"),
            std::string::npos);
}

TEST_F(CompareTest, NoKeyInBothIsAnErrorThatSaysWhy) {
  std::vector<AuditRecord> as, bs;
  for (int64_t i = 0; i < 5; ++i) as.push_back(SampleAudit(kSeed, i));
  for (int64_t i = 5; i < 9; ++i) bs.push_back(SampleAudit(kSeed, i));
  auto a = Make("a", 2, as);
  auto b = Make("b", 3, bs);
  auto empty = Make("empty", 1, {});
  StatusOr<TeacherComparison> c = CompareBanks(*a, *b, {});
  ASSERT_EQ(c.status().code(), StatusCode::kFailedPrecondition);
  EXPECT_NE(c.status().message().find("no audit key is in both banks"), std::string::npos);
  EXPECT_NE(c.status().message().find("5 audits"), std::string::npos) << c.status().message();
  EXPECT_NE(c.status().message().find("4 audits"), std::string::npos) << c.status().message();
  EXPECT_NE(c.status().message().find("same manifest"), std::string::npos);
  c = CompareBanks(*a, *empty, {});
  ASSERT_EQ(c.status().code(), StatusCode::kFailedPrecondition);
  EXPECT_NE(c.status().message().find("bank B holds no audit yet"), std::string::npos)
      << c.status().message();
  // Every common key another image: an error too, not an empty report.
  for (AuditRecord& r : as) r.crop.image_hash = "ffffffffffffffff";
  auto other = Make("other", 1, as);
  auto same = Make("same", 1, std::vector<AuditRecord>(as.begin(), as.end()));
  for (AuditRecord& r : as) r.crop.image_hash = "eeeeeeeeeeeeeeee";
  auto third = Make("third", 2, as);
  c = CompareBanks(*other, *third, {});
  ASSERT_EQ(c.status().code(), StatusCode::kFailedPrecondition);
  EXPECT_NE(c.status().message().find("another image"), std::string::npos);
  EXPECT_TRUE(CompareBanks(*other, *same, {}).ok());
}

TEST_F(CompareTest, TeachersComeFromTheRunLogAndTheAudits) {
  std::vector<AuditRecord> as;
  for (int64_t i = 0; i < 4; ++i) as.push_back(SampleAudit(kSeed, i));
  auto a = Make("a", 1, as);
  auto b = Make("b", 1, as);
  storage::RunInfo run;
  run.model = "m1";
  run.prompt_version = "p1";
  ASSERT_TRUE(a->BeginRun(run).ok());
  ASSERT_TRUE(a->BeginRun(run).ok());
  run.prompt_version = "p2";
  ASSERT_TRUE(a->BeginRun(run).ok());
  StatusOr<TeacherComparison> c = CompareBanks(*a, *b, {});
  ASSERT_TRUE(c.ok());
  // Runs begun in the same millisecond come in run-id order (random ids): the tags' order is
  // not part of the contract.
  ASSERT_EQ(c->a.runs.size(), 2u);
  const size_t p2 = c->a.runs[0].prompt_version == "p2" ? 0 : 1;
  EXPECT_EQ(c->a.runs[1 - p2], (TeacherTag{"m1", "p1", 2}));
  EXPECT_EQ(c->a.runs[p2], (TeacherTag{"m1", "p2", 1}));
  EXPECT_TRUE(c->b.runs.empty());
  EXPECT_NE(FormatComparison(*c).find("m1, prompt p1 (2 runs)"), std::string::npos);
  EXPECT_NE(FormatComparison(*c).find("note: both banks record the same teachers"),
            std::string::npos);
  nlohmann::json j = ComparisonToJson(*c);
  EXPECT_EQ(j["a"]["runs"][p2]["prompt_version"], "p2");
  EXPECT_EQ(j["a"]["runs"][p2]["runs"], 1);
}

TEST_F(CompareTest, EmptyGroupsHaveNoRateInTheJson) {
  std::vector<AuditRecord> as;
  for (int64_t i = 0; i < 3; ++i) {
    as.push_back(SampleAudit(storage::SampleCrop(kSeed, i), i));
    as.back().crop.annotation_class = ObjectClass::kBus;
    as.back().audit.cls = ObjectClass::kBus;
    as.back().audit.attributes.reset();
  }
  auto a = Make("a", 1, as);
  auto b = Make("b", 1, as);
  StatusOr<TeacherComparison> c = CompareBanks(*a, *b, {});
  ASSERT_TRUE(c.ok());
  nlohmann::json j = ComparisonToJson(*c);
  EXPECT_EQ(j["class_agreement"]["by_annotation_class"]["bus"]["rate"], 1.0);
  EXPECT_TRUE(j["class_agreement"]["by_annotation_class"]["car"]["rate"].is_null());
  EXPECT_EQ(j["class_agreement"]["by_annotation_class"]["car"]["compared"], 0);
  EXPECT_TRUE(j["attributes"]["mean_jaccard"].is_null());
  EXPECT_EQ(j["a"]["vs_annotation"]["by_class"]["bus"]["top1_agreement"], 1.0);
  EXPECT_TRUE(j["a"]["vs_annotation"]["by_class"]["car"]["top1_agreement"].is_null());
  EXPECT_EQ(j["a"]["vs_annotation"]["by_reliability"].size(),
            static_cast<size_t>(kNumReliabilityBins));
  EXPECT_FALSE(j["a"]["vs_annotation"].contains("queue"));
  EXPECT_NE(FormatComparison(*c).find("none compared"), std::string::npos);
}

TEST(AttributeJaccardTest, IsIntersectionOverUnionAndOneForTwoEmptySets) {
  std::array<bool, kNumAttributes> x{}, y{};
  EXPECT_EQ(AttributeJaccard(x, y), 1.0);
  x[0] = x[1] = x[2] = true;
  y[1] = y[2] = y[5] = true;
  EXPECT_DOUBLE_EQ(AttributeJaccard(x, y), 2.0 / 4);
  EXPECT_EQ(AttributeJaccard(x, std::array<bool, kNumAttributes>{}), 0.0);
}

std::string Jpeg() {
  cv::Mat img(40, 70, CV_8UC3, cv::Scalar(30, 120, 200));
  std::vector<uchar> buf;
  cv::imencode(".jpg", img, buf);
  return std::string(buf.begin(), buf.end());
}

TEST_F(CompareTest, GalleryShowsEachDisagreementWithBothVerdictsAndSaysWhenNoImages) {
  std::vector<AuditRecord> as, bs;
  for (int64_t i = 0; i < 6; ++i) {
    as.push_back(SampleAudit(storage::SampleCrop(kSeed, i), i));
    as.back().audit.reason = "<b>A's</b> reason " + std::to_string(i);
    bs.push_back(as.back());
    bs.back().audit.reason = "reason of B for " + std::to_string(i);
    if (i % 2 == 0) bs.back().audit.cls = ObjectClassAt((Index(*as.back().audit.cls) + 1) % 10);
  }
  auto a = Make("a", 1, as);
  auto b = Make("b", 1, bs);
  StatusOr<TeacherComparison> c = CompareBanks(*a, *b, {});
  ASSERT_TRUE(c.ok());
  ASSERT_EQ(c->listed.size(), 3u);
  const std::string key0 = c->listed[0].a.key();
  CropLoader loader = [&](const AuditRecord& r) -> StatusOr<std::string> {
    if (r.key() == key0) return Status::NotFound("none");
    return Jpeg();
  };
  const std::string out = dir_ + "/gallery";
  StatusOr<CompareGallerySummary> g = WriteCompareGallery(*c, &loader, out, {});
  ASSERT_TRUE(g.ok()) << g.status().ToString();
  EXPECT_EQ(g->shown, 3);
  EXPECT_EQ(g->missing_images, 1);
  std::ifstream in(out + "/index.html");
  std::string html((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  visa::testing::HtmlCheck check = visa::testing::CheckHtml(html);
  ASSERT_TRUE(check.well_formed) << check.error;
  EXPECT_EQ(check.img_srcs.size(), 2u);
  for (const std::string& src : check.img_srcs) {
    EXPECT_FALSE(cv::imread(out + "/" + src).empty()) << src;
  }
  for (const Disagreement& d : c->listed) {
    EXPECT_NE(html.find(d.a.key()), std::string::npos);
    EXPECT_NE(html.find(*d.b.audit.reason), std::string::npos);
  }
  EXPECT_NE(html.find("&lt;b&gt;A&#39;s&lt;/b&gt;"), std::string::npos);  // escaped
  EXPECT_EQ(html.find("No crop images"), std::string::npos);

  StatusOr<CompareGallerySummary> none = WriteCompareGallery(*c, nullptr, dir_ + "/g2", {});
  ASSERT_TRUE(none.ok());
  EXPECT_EQ(none->missing_images, 3);
  std::ifstream in2(dir_ + "/g2/index.html");
  std::string html2((std::istreambuf_iterator<char>(in2)), std::istreambuf_iterator<char>());
  EXPECT_TRUE(visa::testing::CheckHtml(html2).well_formed);
  EXPECT_NE(html2.find("No crop images"), std::string::npos);
  EXPECT_NE(html2.find("--crops DIR"), std::string::npos);
}

}  // namespace
}  // namespace visa::report

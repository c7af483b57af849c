// `visa stats`, `visa get` and `visa gallery` on a real bank, through the real binary.
#include <gtest/gtest.h>

#include <filesystem>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include "core/record_json.h"
#include "storage/bank.h"
#include "storage/sample_records.h"
#include "tests/tooling/html_check.h"
#include "tests/tooling/subprocess.h"

namespace {

using visa::AuditRecord;
using visa::testing::RunProcess;

class InspectTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = visa::testing::MakeTempDir("inspect");
    bank_ = dir_ + "/bank";
    crops_ = dir_ + "/crops";
    visa::storage::BankOptions o;
    o.create_shards = 4;
    auto bank = visa::storage::Bank::Open(bank_, o);
    ASSERT_TRUE(bank.ok()) << bank.status().ToString();
    for (int i = 0; i < 120; ++i) {
      AuditRecord r = visa::storage::SampleAudit(3, i);
      r.crop.image_path = "img/" + std::to_string(i) + ".jpg";  // keys may hold slashes
      records_.push_back(r);
    }
    auto put = (*bank)->PutAudits(records_, visa::storage::ConflictPolicy::kReplace);
    ASSERT_TRUE(put.ok()) << put.status().ToString();
    std::filesystem::create_directories(crops_ + "/img");
    for (const AuditRecord& r : records_) {
      cv::Mat img(40, 60, CV_8UC3, cv::Scalar(30, 140, 220));
      ASSERT_TRUE(cv::imwrite(crops_ + "/" + r.crop.image_path, img));
    }
  }
  void TearDown() override { std::filesystem::remove_all(dir_); }

  std::string dir_, bank_, crops_;
  std::vector<AuditRecord> records_;
};

TEST_F(InspectTest, StatsJsonMatchesADirectCount) {
  auto r = RunProcess({VISA_BIN, "stats", "--bank", bank_, "--json"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  nlohmann::json j = nlohmann::json::parse(r.out);
  int64_t evaluated = 0, agree = 0, valid = 0;
  for (const AuditRecord& a : records_) {
    valid += a.status == visa::AuditStatus::kValid || a.status == visa::AuditStatus::kRepaired;
    if (!a.crop.annotation_class) continue;
    ++evaluated;
    agree += a.audit.cls == a.crop.annotation_class;
  }
  ASSERT_GT(evaluated, 0);
  EXPECT_EQ(j["diagnostics"]["audited_instances"], 120);
  EXPECT_EQ(j["diagnostics"]["evaluated_audits"], evaluated);
  EXPECT_NEAR(j["diagnostics"]["closed_set_agreement"].get<double>(),
              static_cast<double>(agree) / evaluated, 1e-12);
  EXPECT_EQ(j["diagnostics"]["parse_valid"], valid);
  EXPECT_EQ(j["generation_cost"]["audits"], 120);
  EXPECT_GT(j["generation_cost"]["bank_bytes"].get<int64_t>(), 0);

  auto text = RunProcess({VISA_BIN, "stats", "--bank", bank_});
  ASSERT_EQ(text.exit_code, 0) << text.err;
  for (const char* section : {"Audit diagnostics", "By visibility", "By annotation class",
                              "By visual reliability", "Generation cost", "parse-valid"}) {
    EXPECT_NE(text.out.find(section), std::string::npos) << section;
  }
}

TEST_F(InspectTest, GetPrintsOneAuditAndNamesAMissingKey) {
  const AuditRecord& want = records_[7];
  auto r = RunProcess({VISA_BIN, "get", want.key(), "--bank", bank_, "--json"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  auto got = visa::AuditRecordFromJsonLine(r.out.substr(0, r.out.size() - 1));
  ASSERT_TRUE(got.ok()) << got.status().ToString();
  EXPECT_EQ(*got, want);
  auto readable = RunProcess({VISA_BIN, "get", want.key(), "--bank", bank_});
  EXPECT_NE(readable.out.find("teacher class"), std::string::npos);
  auto missing = RunProcess({VISA_BIN, "get", "nosuchkey", "--bank", bank_});
  EXPECT_EQ(missing.exit_code, 1);
  EXPECT_NE(missing.err.find("nosuchkey"), std::string::npos) << missing.err;
  auto no_bank = RunProcess({VISA_BIN, "get", "k", "--bank", dir_ + "/nobank"});
  EXPECT_EQ(no_bank.exit_code, 1);
  EXPECT_NE(no_bank.err.find("--bank"), std::string::npos) << no_bank.err;
}

TEST_F(InspectTest, GalleryPageIsWellFormedAndEveryImageDecodes) {
  std::string out = dir_ + "/gallery";
  auto r = RunProcess({VISA_BIN, "gallery", "--bank", bank_, "--crops", crops_, "--out", out});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(r.out.find("without an image"), std::string::npos) << r.out;
  auto check = visa::testing::CheckHtml(visa::testing::ReadFile(out + "/index.html"));
  ASSERT_TRUE(check.well_formed) << check.error;
  ASSERT_GE(check.img_srcs.size(), 4u);  // plots + 120 crops in 48-crop sheets
  for (const std::string& src : check.img_srcs) {
    EXPECT_FALSE(cv::imread(out + "/" + src).empty()) << src;
  }
  auto bad = RunProcess({VISA_BIN, "gallery", "--bank", bank_, "--crops", crops_, "--out", out,
                         "--class", "spaceship"});
  EXPECT_EQ(bad.exit_code, 2);
  EXPECT_NE(bad.err.find("--class"), std::string::npos);
}

TEST_F(InspectTest, GalleryWithoutAnyCropImageFailsNamingWhereItLooked) {
  const std::string empty = dir_ + "/not-the-crops";
  std::filesystem::create_directories(empty);
  auto r = RunProcess(
      {VISA_BIN, "gallery", "--bank", bank_, "--crops", empty, "--out", dir_ + "/gallery-empty"});
  EXPECT_EQ(r.exit_code, 1) << r.out;
  EXPECT_NE(r.err.find("has an image under --crops " + empty), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("looked for " + std::filesystem::weakly_canonical(empty).string() + "/"),
            std::string::npos)
      << r.err;
}

}  // namespace

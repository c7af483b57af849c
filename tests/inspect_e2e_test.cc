// `visa stats`, `visa get` and `visa gallery` on a real bank, through the real binary.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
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

// A class without audits has no agreement: '-' in the table and null in JSON, never 0.0%.
TEST_F(InspectTest, StatsShowADashForGroupsWithoutAudits) {
  const std::string bank = dir_ + "/one-class";
  visa::storage::BankOptions o;
  o.create_shards = 1;
  auto b = visa::storage::Bank::Open(bank, o);
  ASSERT_TRUE(b.ok()) << b.status().ToString();
  AuditRecord r = records_[0];
  r.crop.annotation_class = visa::ObjectClass::kCar;
  r.audit.cls = visa::ObjectClass::kCar;
  r.status = visa::AuditStatus::kValid;
  ASSERT_TRUE((*b)->PutAudits({r}, visa::storage::ConflictPolicy::kReplace).ok());
  b->reset();
  auto j = RunProcess({VISA_BIN, "stats", "--bank", bank, "--json"});
  ASSERT_EQ(j.exit_code, 0) << j.err;
  nlohmann::json s = nlohmann::json::parse(j.out);
  EXPECT_EQ(s["by_class"]["car"]["top1_agreement"], 1.0);
  EXPECT_TRUE(s["by_class"]["bus"]["top1_agreement"].is_null()) << s["by_class"]["bus"];
  EXPECT_TRUE(s["by_class"]["bus"]["mean_confidence"].is_null());
  EXPECT_EQ(s["by_class"]["bus"]["audits"], 0);
  auto text = RunProcess({VISA_BIN, "stats", "--bank", bank});
  ASSERT_EQ(text.exit_code, 0) << text.err;
  const size_t bus = text.out.find("\n  bus ");
  ASSERT_NE(bus, std::string::npos) << text.out;
  const std::string row = text.out.substr(bus + 1, text.out.find('\n', bus + 1) - bus - 1);
  EXPECT_EQ(row.find('%'), std::string::npos) << row;
  EXPECT_NE(row.find(" - "), std::string::npos) << row;
  const size_t car = text.out.find("\n  car ");
  ASSERT_NE(car, std::string::npos);
  EXPECT_NE(text.out.substr(car, 60).find("100.0%"), std::string::npos) << text.out.substr(car, 60);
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
  // A prefix of a real key (as copied from a narrow column) says that keys are whole.
  auto prefix = RunProcess({VISA_BIN, "get", want.key().substr(0, 6), "--bank", bank_});
  EXPECT_EQ(prefix.exit_code, 1);
  EXPECT_NE(prefix.err.find("keys are whole: give the full audit key"), std::string::npos)
      << prefix.err;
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
  ASSERT_GE(check.img_srcs.size(), 122u);  // 120 thumbnails + 2 plots
  for (const std::string& src : check.img_srcs) {
    EXPECT_FALSE(cv::imread(out + "/" + src).empty()) << src;
  }
  auto bad = RunProcess({VISA_BIN, "gallery", "--bank", bank_, "--crops", crops_, "--out", out,
                         "--class", "spaceship"});
  EXPECT_EQ(bad.exit_code, 2);
  EXPECT_NE(bad.err.find("--class"), std::string::npos);
  auto typo = RunProcess({VISA_BIN, "gallery", "--bank", bank_, "--crops", crops_, "--out", out,
                          "--class", "pedestrain"});
  EXPECT_EQ(typo.exit_code, 2);
  EXPECT_NE(typo.err.find("did you mean 'pedestrian'?"), std::string::npos) << typo.err;
  EXPECT_NE(typo.err.find("traffic_cone"), std::string::npos) << typo.err;
}

// The page as a researcher first sees it, rendered by headless Chromium: the first screen
// (1280 x 800) shows crops (the crops' orange fills part of it), the disagreements' crops are
// above the agreements', and the DOM holds the sections in that order.
TEST_F(InspectTest, GalleryFirstScreenShowsCropsInABrowser) {
  ASSERT_TRUE(std::filesystem::exists(VISA_CHROMIUM))
      << VISA_CHROMIUM << " is missing: run deploy/setup.sh (it installs chromium)";
  // The disagreements blue, the rest orange, so the screenshot tells which section is where.
  for (const AuditRecord& r : records_) {
    const bool disagrees =
        r.audit.cls && r.crop.annotation_class && *r.audit.cls != *r.crop.annotation_class &&
        r.status != visa::AuditStatus::kInvalid && r.status != visa::AuditStatus::kFailed;
    cv::Mat img(40, 60, CV_8UC3, disagrees ? cv::Scalar(220, 60, 20) : cv::Scalar(30, 140, 220));
    ASSERT_TRUE(cv::imwrite(crops_ + "/" + r.crop.image_path, img));
  }
  const std::string out = dir_ + "/gallery";
  auto r = RunProcess({VISA_BIN, "gallery", "--bank", bank_, "--crops", crops_, "--out", out});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const std::string shot = dir_ + "/shot.png", profile = dir_ + "/chromium-profile";
  const std::string url = "file://" + out + "/index.html";
  auto c = RunProcess({VISA_CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu",
                       "--hide-scrollbars", "--user-data-dir=" + profile, "--window-size=1280,800",
                       "--screenshot=" + shot, url});
  ASSERT_EQ(c.exit_code, 0) << c.err;
  cv::Mat png = cv::imread(shot);
  ASSERT_FALSE(png.empty()) << c.err;
  ASSERT_EQ(png.rows, 800);
  auto near = [](const cv::Vec3b& p, const cv::Scalar& want) {
    return std::abs(p[0] - want[0]) < 40 && std::abs(p[1] - want[1]) < 40 &&
           std::abs(p[2] - want[2]) < 40;
  };
  int64_t blue = 0, orange = 0;
  int first_blue = -1, first_orange = -1;
  for (int y = 0; y < png.rows; ++y) {
    for (int x = 0; x < png.cols; ++x) {
      const cv::Vec3b& p = png.at<cv::Vec3b>(y, x);
      if (near(p, cv::Scalar(220, 60, 20))) {
        ++blue;
        if (first_blue < 0) first_blue = y;
      } else if (near(p, cv::Scalar(30, 140, 220))) {
        ++orange;
        if (first_orange < 0) first_orange = y;
      }
    }
  }
  // At least a row of thumbnails' worth of crop pixels on the first screen.
  EXPECT_GT(blue + orange, 8 * 128 * 60) << "blue " << blue << ", orange " << orange;
  ASSERT_GT(blue, 0) << "no disagreement crop on the first screen";
  EXPECT_LT(first_blue, 250) << "the first crop starts below the fold's top third";
  if (first_orange >= 0) {
    EXPECT_LT(first_blue, first_orange);
  }

  auto dom = RunProcess({VISA_CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu",
                         "--user-data-dir=" + profile, "--dump-dom", url});
  ASSERT_EQ(dom.exit_code, 0) << dom.err;
  const size_t dis = dom.out.find("id=\"disagree\""), inv = dom.out.find("id=\"invalid\""),
               agr = dom.out.find("id=\"agree\"");
  ASSERT_NE(dis, std::string::npos) << dom.out.substr(0, 2000);
  EXPECT_TRUE(inv == std::string::npos || dis < inv);
  EXPECT_TRUE(agr == std::string::npos || dis < agr);
}

// The wrong kind of path as --bank says what it is and the command that fits.
TEST_F(InspectTest, StatsOfAPathThatIsNoBankNamesWhatItIs) {
  const std::string export_file = dir_ + "/audits.jsonl";
  auto ex = RunProcess({VISA_BIN, "export", "--bank", bank_, "--out", export_file});
  ASSERT_EQ(ex.exit_code, 0) << ex.err;
  std::filesystem::create_directories(dir_ + "/crops-only");
  std::ofstream(dir_ + "/crops-only/manifest.jsonl")
      << R"({"audit_key": "k", "image_path": "crops/k.jpg"})"
      << "\n";
  const std::vector<std::pair<std::string, std::string>> cases = {
      {export_file, "--bank " + export_file +
                        ": an audit export (JSONL of audit records), not a bank: read it into "
                        "a bank with `visa import --in " +
                        export_file},
      {dir_ + "/crops-only", "a crop directory (manifest.jsonl: crops, no audits), not a bank"},
      {dir_ + "/nowhere", "no such directory"}};
  for (const auto& [path, want] : cases) {
    auto r = RunProcess({VISA_BIN, "stats", "--bank", path});
    EXPECT_EQ(r.exit_code, 1) << path;
    EXPECT_NE(r.err.find(want), std::string::npos) << r.err;
    EXPECT_EQ(r.err.find("no shard files"), std::string::npos) << r.err;
  }
}

TEST_F(InspectTest, GalleryWhoseFiltersMatchNothingSaysSo) {
  auto r = RunProcess({VISA_BIN, "gallery", "--bank", bank_, "--crops", crops_, "--out",
                       dir_ + "/gallery-none", "--status", "failed", "--class", "trailer"});
  EXPECT_EQ(r.exit_code, 1) << r.out;
  EXPECT_NE(r.err.find("none of the 120 audits in the bank matches --class trailer --status "
                       "failed: the page is empty; drop or change a filter"),
            std::string::npos)
      << r.err;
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

#include "report/gallery.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "storage/sample_records.h"
#include "storage/test_bank.h"
#include "tests/tooling/html_check.h"
#include "tests/tooling/subprocess.h"

namespace visa::gallery {
namespace {

AuditRecord Record(const std::string& key, ObjectClass teacher, ObjectClass annotation,
                   double reliability) {
  AuditRecord r;
  r.crop.audit_key = key;
  r.crop.annotation_class = annotation;
  r.audit.cls = teacher;
  r.audit.confidence = 0.8;
  r.audit.reliability = reliability;
  r.audit.reason = "a <long> \"body\" & windows";
  r.status = AuditStatus::kValid;
  return r;
}

std::string Jpeg(cv::Scalar bgr) {
  cv::Mat img(60, 90, CV_8UC3, bgr);
  std::vector<uchar> buf;
  cv::imencode(".jpg", img, buf);
  return std::string(buf.begin(), buf.end());
}

class GalleryTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = visa::testing::MakeTempDir("gallery");
    records_ = {Record("a", ObjectClass::kBus, ObjectClass::kBus, 0.9),
                Record("b", ObjectClass::kTruck, ObjectClass::kBus, 0.5),
                Record("c", ObjectClass::kCar, ObjectClass::kCar, 0.1)};
    AuditRecord invalid;
    invalid.crop.audit_key = "d";
    invalid.crop.annotation_class = ObjectClass::kPedestrian;
    invalid.status = AuditStatus::kInvalid;
    invalid.error = "no JSON object";
    records_.push_back(invalid);
  }
  void TearDown() override {
    if (std::getenv("VISA_KEEP_GALLERY") == nullptr) std::filesystem::remove_all(dir_);
  }

  std::string dir_;
  std::vector<AuditRecord> records_;
};

TEST_F(GalleryTest, WritesAWellFormedPageWhoseImagesAllDecode) {
  report::CropLoader loader = [](const AuditRecord& r) -> StatusOr<std::string> {
    if (r.key() == "c") return Status::NotFound("crop c");
    return Jpeg({40, 90, 200});
  };
  report::GalleryOptions o;
  o.get_command = "--bank bank/";
  StatusOr<report::GallerySummary> s = report::WriteGallery(records_, loader, dir_, o);
  ASSERT_TRUE(s.ok()) << s.status().ToString();
  EXPECT_EQ(s->records, 4);
  EXPECT_EQ(s->shown, 4);
  EXPECT_EQ(s->sheets, 3);          // disagreements, invalid, agreements
  EXPECT_EQ(s->missing_images, 1);  // "c" not found

  std::string html = visa::testing::ReadFile(dir_ + "/index.html");
  visa::testing::HtmlCheck check = visa::testing::CheckHtml(html);
  ASSERT_TRUE(check.well_formed) << check.error;
  ASSERT_EQ(check.img_srcs.size(), 5u);  // three thumbnails, confusion, reliability
  for (const std::string& src : check.img_srcs) {
    cv::Mat img = cv::imread(dir_ + "/" + src);
    EXPECT_FALSE(img.empty()) << src;
  }
  // Reasons are escaped, never raw markup.
  EXPECT_NE(html.find("a &lt;long&gt; &quot;body&quot; &amp; windows"), std::string::npos);
  EXPECT_EQ(html.find("<long>"), std::string::npos);
  EXPECT_NE(html.find("66.7% of 3"), std::string::npos);  // a and c agree, b does not
}

TEST_F(GalleryTest, DisagreementsAndInvalidAuditsComeFirstWithCountsKeysAndReasons) {
  report::CropLoader loader = [](const AuditRecord&) -> StatusOr<std::string> {
    return Jpeg({40, 90, 200});
  };
  records_.push_back(Record("e", ObjectClass::kConstructionVehicle, ObjectClass::kTruck, 0.7));
  records_.back().audit.reason = "a tracked excavator arm";
  report::GalleryOptions o;
  o.get_command = "--bank bank/";
  ASSERT_TRUE(report::WriteGallery(records_, loader, dir_, o).ok());
  const std::string html = visa::testing::ReadFile(dir_ + "/index.html");
  const size_t dis = html.find("<h2 id=\"disagree\">Disagreements (2)</h2>");
  const size_t inv = html.find("<h2 id=\"invalid\">Invalid audits (1)</h2>");
  const size_t agr = html.find("<h2 id=\"agree\">Agreements (2)</h2>");
  const size_t plots = html.find("id=\"plots\"");
  ASSERT_NE(dis, std::string::npos) << html;
  ASSERT_NE(inv, std::string::npos);
  ASSERT_NE(agr, std::string::npos);
  EXPECT_LT(dis, inv);
  EXPECT_LT(inv, agr);
  EXPECT_LT(agr, plots);
  // The legend says what T and A are.
  EXPECT_NE(html.find("<b>T</b> = the teacher"), std::string::npos);
  EXPECT_NE(html.find("<b>A</b> = the annotation"), std::string::npos);
  // Numbers as text, a long class shortened as in the metrics table (full name on hover), key
  // and command as copyable text.
  const size_t cell_e = html.find("crop e");
  ASSERT_NE(cell_e, std::string::npos);
  EXPECT_LT(cell_e, inv);  // e is a disagreement
  EXPECT_NE(
      html.find("T <abbr title=\"construction_vehicle\">const.veh</abbr> c 0.80 r 0.70", cell_e),
      std::string::npos);
  EXPECT_NE(html.find("<code class=\"key\">e</code><code class=\"cmd\">visa get e --bank "
                      "bank/</code>",
                      cell_e),
            std::string::npos);
  // The reason is on the page in the disagreement section, not only in a tooltip.
  const size_t why = html.find("<p class=\"why\">a tracked excavator arm</p>");
  EXPECT_NE(why, std::string::npos);
  EXPECT_LT(why, inv);
  // The invalid audit's error shows in its section.
  const size_t err = html.find("<p class=\"why\">no JSON object</p>");
  EXPECT_GT(err, inv);
  EXPECT_LT(err, agr);
  EXPECT_EQ(html.find("title=\"a "), std::string::npos);  // no reason hidden in a title
}

TEST_F(GalleryTest, MaxCropsKeepsTheDisagreementsFirst) {
  report::CropLoader loader = [](const AuditRecord&) -> StatusOr<std::string> {
    return Jpeg({40, 90, 200});
  };
  report::GalleryOptions o;
  o.max_crops = 1;
  StatusOr<report::GallerySummary> s = report::WriteGallery(records_, loader, dir_, o);
  ASSERT_TRUE(s.ok());
  EXPECT_EQ(s->shown, 1);
  const std::string html = visa::testing::ReadFile(dir_ + "/index.html");
  EXPECT_NE(html.find("alt=\"crop b\""), std::string::npos);  // b is the disagreement
  EXPECT_NE(html.find("Agreements (2, 0 shown)"), std::string::npos);
}

TEST_F(GalleryTest, FiltersKeepWhatTheyName) {
  report::GalleryOptions o;
  o.disagree_only = true;
  EXPECT_FALSE(report::Keeps(records_[0], o));
  EXPECT_TRUE(report::Keeps(records_[1], o));
  EXPECT_FALSE(report::Keeps(records_[3], o));  // unknown teacher class is not a disagreement
  report::GalleryOptions by_class;
  by_class.cls = ObjectClass::kTruck;
  EXPECT_TRUE(report::Keeps(records_[1], by_class));
  EXPECT_FALSE(report::Keeps(records_[2], by_class));
  report::GalleryOptions by_status;
  by_status.status = AuditStatus::kInvalid;
  EXPECT_TRUE(report::Keeps(records_[3], by_status));
  EXPECT_FALSE(report::Keeps(records_[0], by_status));
  report::CropLoader loader = [](const AuditRecord&) -> StatusOr<std::string> {
    return Jpeg({0, 0, 0});
  };
  StatusOr<report::GallerySummary> s = report::WriteGallery(records_, loader, dir_, o);
  ASSERT_TRUE(s.ok());
  EXPECT_EQ(s->kept, 1);
  EXPECT_EQ(s->shown, 1);
}

TEST_F(GalleryTest, BadOptionsAreRefused) {
  report::CropLoader loader = [](const AuditRecord&) -> StatusOr<std::string> {
    return std::string();
  };
  report::GalleryOptions o;
  o.thumb = 4;
  EXPECT_EQ(report::WriteGallery(records_, loader, dir_, o).status().code(),
            StatusCode::kInvalidArgument);
}

// A bank of more records than one scan chunk per shard, some with a reliability on a bin's edge
// and some with a reliability but no class (what the plot once left out): the gallery, reading
// the bank a page at a time, plots exactly the reliability cells of `visa stats` (Bank::Stats).
TEST_F(GalleryTest, ReliabilityPlotHasTheCellsOfVisaStatsOverABankReadAPageAtATime) {
  auto bank = storage::OpenTestBank(dir_ + "/bank", /*create_shards=*/2);
  ASSERT_NE(bank, nullptr);
  std::vector<AuditRecord> audits;
  int classless_with_reliability = 0;
  for (int64_t i = 0; i < 700; ++i) {
    AuditRecord r = storage::SampleAudit(/*seed=*/5, i);
    if (r.status == AuditStatus::kInvalid || r.status == AuditStatus::kFailed) {
      audits.push_back(r);
      continue;
    }
    if (i % 11 == 0) r.audit.reliability = 0.2 * static_cast<double>(i % 6);  // 0, .2, .., 1
    if (i % 7 == 0 && r.audit.reliability && r.crop.annotation_class) {
      r.audit.cls.reset();  // repaired, no class: `visa stats` counts a disagreement
      r.status = AuditStatus::kRepaired;
      ++classless_with_reliability;
    }
    audits.push_back(r);
  }
  ASSERT_GT(classless_with_reliability, 0);
  ASSERT_TRUE(bank->CommitAudits(audits).ok());
  StatusOr<BankStats> stats = bank->Stats();
  ASSERT_TRUE(stats.ok()) << stats.status().ToString();

  int scanned = 0;
  const report::RecordScan scan = [&](const std::function<Status(const AuditRecord&)>& fn) {
    return bank->ForEachAudit({}, [&](const AuditRecord& r) {
      ++scanned;
      return fn(r);
    });
  };
  report::CropLoader loader = [](const AuditRecord&) -> StatusOr<std::string> {
    return Jpeg({90, 90, 90});
  };
  report::GalleryOptions o;
  o.max_crops = 12;
  StatusOr<report::GallerySummary> s = report::WriteGallery(scan, loader, dir_ + "/g", o);
  ASSERT_TRUE(s.ok()) << s.status().ToString();
  EXPECT_EQ(scanned, 700);
  EXPECT_EQ(s->records, 700);
  EXPECT_EQ(s->shown, 12);
  int64_t plotted = 0;
  for (int b = 0; b < kNumReliabilityBins; ++b) {
    SCOPED_TRACE(ReliabilityBinName(b));
    storage::ExpectSameCell(s->by_reliability[b], stats->by_reliability[b]);
    plotted += s->by_reliability[b].audits;
  }
  EXPECT_GT(plotted, 0);
  EXPECT_FALSE(cv::imread(dir_ + "/g/reliability.png").empty());

  // A scan's error stops the gallery and is returned as it is.
  const report::RecordScan broken = [](const std::function<Status(const AuditRecord&)>&) {
    return Status::Unavailable("shard 1 is gone");
  };
  EXPECT_EQ(report::WriteGallery(broken, loader, dir_ + "/g2", o).status().message(),
            "shard 1 is gone");
}

}  // namespace
}  // namespace visa::gallery

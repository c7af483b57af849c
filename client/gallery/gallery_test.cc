#include "client/gallery/gallery.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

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
  CropLoader loader = [](const AuditRecord& r) -> StatusOr<std::string> {
    if (r.key() == "c") return Status::NotFound("crop c");
    return Jpeg({40, 90, 200});
  };
  GalleryOptions o;
  o.columns = 3;
  o.rows_per_sheet = 1;
  StatusOr<GallerySummary> s = WriteGallery(records_, loader, dir_, o);
  ASSERT_TRUE(s.ok()) << s.status().ToString();
  EXPECT_EQ(s->records, 4);
  EXPECT_EQ(s->shown, 4);
  EXPECT_EQ(s->sheets, 2);          // 3 per sheet
  EXPECT_EQ(s->missing_images, 1);  // "c" not found

  std::string html = visa::testing::ReadFile(dir_ + "/index.html");
  visa::testing::HtmlCheck check = visa::testing::CheckHtml(html);
  ASSERT_TRUE(check.well_formed) << check.error;
  ASSERT_EQ(check.img_srcs.size(), 4u);  // confusion, reliability, two sheets
  for (const std::string& src : check.img_srcs) {
    cv::Mat img = cv::imread(dir_ + "/" + src);
    EXPECT_FALSE(img.empty()) << src;
  }
  // Reasons are escaped, never raw markup.
  EXPECT_NE(html.find("a &lt;long&gt; &quot;body&quot; &amp; windows"), std::string::npos);
  EXPECT_EQ(html.find("<long>"), std::string::npos);
  EXPECT_NE(html.find("66.7% of 3"), std::string::npos);  // a and c agree, b does not
}

TEST_F(GalleryTest, FiltersKeepWhatTheyName) {
  GalleryOptions o;
  o.disagree_only = true;
  EXPECT_FALSE(Keeps(records_[0], o));
  EXPECT_TRUE(Keeps(records_[1], o));
  EXPECT_FALSE(Keeps(records_[3], o));  // unknown teacher class is not a disagreement
  GalleryOptions by_class;
  by_class.cls = ObjectClass::kTruck;
  EXPECT_TRUE(Keeps(records_[1], by_class));
  EXPECT_FALSE(Keeps(records_[2], by_class));
  GalleryOptions by_status;
  by_status.status = AuditStatus::kInvalid;
  EXPECT_TRUE(Keeps(records_[3], by_status));
  EXPECT_FALSE(Keeps(records_[0], by_status));
  CropLoader loader = [](const AuditRecord&) -> StatusOr<std::string> { return Jpeg({0, 0, 0}); };
  StatusOr<GallerySummary> s = WriteGallery(records_, loader, dir_, o);
  ASSERT_TRUE(s.ok());
  EXPECT_EQ(s->kept, 1);
  EXPECT_EQ(s->shown, 1);
}

TEST_F(GalleryTest, BadOptionsAreRefused) {
  CropLoader loader = [](const AuditRecord&) -> StatusOr<std::string> { return std::string(); };
  GalleryOptions o;
  o.thumb = 4;
  EXPECT_EQ(WriteGallery(records_, loader, dir_, o).status().code(), StatusCode::kInvalidArgument);
}

}  // namespace
}  // namespace visa::gallery

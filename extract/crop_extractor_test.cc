#include "extract/crop_extractor.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <opencv2/imgcodecs.hpp>

#include "core/record_json.h"
#include "core/shard.h"
#include "nuscenes/reader.h"
#include "sim/synthetic_dataset.h"
#include "tests/tooling/counting_job.h"
#include "tests/tooling/subprocess.h"

namespace visa::extract {
namespace {

namespace fs = std::filesystem;

class CropExtractorTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    root_ = new std::string(visa::testing::MakeTempDir("extract"));
    sim::GeneratorOptions g;
    g.out = *root_;
    g.scenes = 1;
    g.samples_per_scene = 3;
    g.objects_per_scene = 30;
    g.seed = 9;
    g.occupancy = false;
    ASSERT_TRUE(sim::GenerateDataset(g).ok());
  }
  void SetUp() override {
    auto ds = nuscenes::LoadDataset({*root_, "v1.0-trainval"});
    ASSERT_TRUE(ds.ok()) << ds.status().ToString();
    ds_ = std::move(*ds);
    plan_ = nuscenes::PlanCrops(*ds_, nuscenes::SelectOptions());
    ASSERT_GE(plan_.size(), 5u);
  }
  ExtractOptions Options(const std::string& name, int threads = 2) {
    ExtractOptions o;
    o.out = *root_ + "/" + name;
    o.threads = threads;
    return o;
  }
  static std::string* root_;
  std::unique_ptr<nuscenes::Dataset> ds_;
  std::vector<nuscenes::PlannedCrop> plan_;
};
std::string* CropExtractorTest::root_ = nullptr;

TEST_F(CropExtractorTest, WritesOneJpegAndOneManifestLinePerPlannedCrop) {
  ExtractOptions o = Options("a");
  auto st = ExtractCrops(*ds_, plan_, o, nullptr);
  ASSERT_TRUE(st.ok()) << st.status().ToString();
  EXPECT_EQ(st->written, static_cast<int64_t>(plan_.size()));
  std::set<int> sources;
  for (const auto& p : plan_) sources.insert(p.sample_data);
  EXPECT_EQ(st->images, static_cast<int64_t>(sources.size()));  // each image decoded once
  auto m = ReadManifest(o.out + "/manifest.jsonl");
  ASSERT_TRUE(m.ok());
  ASSERT_EQ(m->size(), plan_.size());
  std::map<std::string, CropRecord> by_key;
  for (const CropRecord& r : *m) by_key[r.audit_key] = r;
  for (const auto& p : plan_) {
    ASSERT_TRUE(by_key.count(p.record.audit_key));
    const CropRecord& r = by_key[p.record.audit_key];
    EXPECT_EQ(r.image_path, CropPath(r.audit_key));
    EXPECT_EQ(r.tight_box, p.record.tight_box);
    EXPECT_EQ(r.padded_box, p.record.padded_box);
    const std::string bytes = visa::testing::ReadFile(o.out + "/" + r.image_path);
    EXPECT_EQ(r.image_hash, Hex64(Fnv1a64(bytes)));
    cv::Mat crop = cv::imread(o.out + "/" + r.image_path);
    ASSERT_FALSE(crop.empty());
    EXPECT_EQ(crop.cols, r.crop_width);
    EXPECT_EQ(crop.rows, r.crop_height);
    EXPECT_EQ(r.crop_width, static_cast<int>(r.padded_box.width()));
    EXPECT_GE(r.tight_box.width(), 24);
  }
  // One thread gives the same crops.
  ExtractOptions one = Options("b", 1);
  ASSERT_TRUE(ExtractCrops(*ds_, plan_, one, nullptr).ok());
  auto m1 = ReadManifest(one.out + "/manifest.jsonl");
  ASSERT_TRUE(m1.ok());
  for (const CropRecord& r : *m1) EXPECT_EQ(r, by_key[r.audit_key]);
}

TEST_F(CropExtractorTest, MaxCropPixelsResizesOnlyTheCropsOverTheBudget) {
  // The budget: the median crop's area, so that some crops are over it and some under.
  std::vector<int64_t> areas;
  for (const auto& p : plan_) {
    areas.push_back(static_cast<int64_t>(p.record.crop_width) * p.record.crop_height);
  }
  std::sort(areas.begin(), areas.end());
  const int64_t budget = areas[areas.size() / 2];
  ExtractOptions full = Options("budget-off");
  ASSERT_TRUE(ExtractCrops(*ds_, plan_, full, nullptr).ok());
  ExtractOptions o = Options("budget");
  o.max_crop_pixels = budget;
  ASSERT_TRUE(ExtractCrops(*ds_, plan_, o, nullptr).ok());
  auto before = ReadManifest(full.out + "/manifest.jsonl");
  auto after = ReadManifest(o.out + "/manifest.jsonl");
  ASSERT_TRUE(before.ok() && after.ok());
  std::map<std::string, CropRecord> orig;
  for (const CropRecord& r : *before) orig[r.audit_key] = r;
  int resized = 0, untouched = 0;
  for (const CropRecord& r : *after) {
    const CropRecord& b = orig.at(r.audit_key);
    cv::Mat crop = cv::imread(o.out + "/" + r.image_path);
    ASSERT_FALSE(crop.empty());
    EXPECT_EQ(crop.cols, r.crop_width);
    EXPECT_EQ(crop.rows, r.crop_height);
    if (static_cast<int64_t>(b.crop_width) * b.crop_height <= budget) {
      ++untouched;  // the same file, byte for byte
      EXPECT_EQ(r.crop_width, b.crop_width);
      EXPECT_EQ(r.crop_height, b.crop_height);
      EXPECT_EQ(r.image_hash, b.image_hash);
    } else {
      ++resized;
      EXPECT_LE(static_cast<int64_t>(r.crop_width) * r.crop_height, budget) << r.audit_key;
      EXPECT_LT(r.crop_width, b.crop_width);
      const double ratio = static_cast<double>(b.crop_width) / b.crop_height;
      EXPECT_NEAR(static_cast<double>(r.crop_width) / r.crop_height, ratio,
                  ratio * (1.0 / r.crop_width + 1.0 / r.crop_height))
          << r.audit_key << ": aspect ratio";
      EXPECT_EQ(r.padded_box, b.padded_box);  // the box in the source image stays
    }
  }
  EXPECT_GT(resized, 0);
  EXPECT_GT(untouched, 0);
  o.max_crop_pixels = -1;
  o.out += "-bad";
  EXPECT_EQ(ExtractCrops(*ds_, plan_, o, nullptr).status().code(), StatusCode::kInvalidArgument);
}

TEST_F(CropExtractorTest, ResumesAfterACrashAndAnInterrupt) {
  ExtractOptions o = Options("resume", 1);
  visa::testing::CountingJob stop_after_two_images(/*stop_at_poll=*/3);
  auto st = ExtractCrops(*ds_, plan_, o, &stop_after_two_images);
  ASSERT_TRUE(st.ok());
  EXPECT_TRUE(st->interrupted);
  EXPECT_EQ(st->images, 2);
  ASSERT_LT(st->written, static_cast<int64_t>(plan_.size()));
  const int64_t first = st->written;
  // A crash mid-line: a torn last line is dropped and that crop redone.
  const std::string manifest = o.out + "/manifest.jsonl";
  std::string text = visa::testing::ReadFile(manifest);
  std::ofstream(manifest, std::ios::app) << text.substr(0, text.find('\n') / 2);
  st = ExtractCrops(*ds_, plan_, o, nullptr);
  ASSERT_TRUE(st.ok()) << st.status().ToString();
  EXPECT_EQ(st->skipped, first);
  EXPECT_EQ(st->written, static_cast<int64_t>(plan_.size()) - first);
  auto m = ReadManifest(manifest);
  ASSERT_TRUE(m.ok());
  EXPECT_EQ(m->size(), plan_.size());
  // A crop file deleted since: redone; nothing else.
  fs::remove(o.out + "/" + (*m)[0].image_path);
  st = ExtractCrops(*ds_, plan_, o, nullptr);
  ASSERT_TRUE(st.ok());
  EXPECT_EQ(st->written, 1);
  EXPECT_TRUE(fs::exists(o.out + "/" + (*m)[0].image_path));
  st = ExtractCrops(*ds_, plan_, o, nullptr);
  EXPECT_EQ(st->written, 0);
  EXPECT_EQ(st->skipped, static_cast<int64_t>(plan_.size()));
}

TEST_F(CropExtractorTest, BadInputIsAClearError) {
  // A corrupt line in the middle of the manifest.
  ExtractOptions o = Options("corrupt");
  ASSERT_TRUE(ExtractCrops(*ds_, plan_, o, nullptr).ok());
  std::string text = visa::testing::ReadFile(o.out + "/manifest.jsonl");
  std::ofstream(o.out + "/manifest.jsonl") << "{not json}\n" << text;
  auto st = ExtractCrops(*ds_, plan_, o, nullptr);
  EXPECT_EQ(st.status().code(), StatusCode::kDataLoss);
  EXPECT_NE(st.status().message().find("manifest.jsonl:1"), std::string::npos);
  // A missing, undecodable or lying source image skips its view with a warning naming the
  // file; the other views are written, and a rerun once it is back writes the rest.
  const std::string img = *root_ + "/" + ds_->data(plan_[0].sample_data).filename;
  int64_t in_view = 0;
  for (const nuscenes::PlannedCrop& p : plan_) in_view += p.sample_data == plan_[0].sample_data;
  const std::string saved = visa::testing::ReadFile(img);
  std::string lying = saved;  // the frame header says 30000x30000
  for (size_t i = 2; i + 9 < lying.size();
       i += 2 + ((static_cast<unsigned char>(lying[i + 2]) << 8) |
                 static_cast<unsigned char>(lying[i + 3]))) {
    if (static_cast<unsigned char>(lying[i + 1]) == 0xC0) {
      lying.replace(i + 5, 4, std::string("\x75\x30\x75\x30", 4));
      break;
    }
  }
  struct Bad {
    const char* name;
    std::string bytes;  // empty: no file
    const char* says;
  };
  int run = 0;
  for (const Bad& b : {Bad{"missing", "", "no such file"}, Bad{"not an image", "not a jpeg", ""},
                       Bad{"lying header", lying, "30000x30000 by its header"}}) {
    SCOPED_TRACE(b.name);
    fs::remove(img);
    if (!b.bytes.empty()) std::ofstream(img, std::ios::binary) << b.bytes;
    ExtractOptions m = Options("bad" + std::to_string(run++), 1);
    st = ExtractCrops(*ds_, plan_, m, nullptr);
    ASSERT_TRUE(st.ok()) << st.status().ToString();
    EXPECT_EQ(st->skipped_views, 1);
    EXPECT_EQ(st->skipped_view_crops, in_view);
    EXPECT_EQ(st->written, static_cast<int64_t>(plan_.size()) - in_view);
    ASSERT_EQ(st->warnings.size(), 1u);
    EXPECT_NE(st->warnings[0].find(ds_->data(plan_[0].sample_data).filename), std::string::npos)
        << st->warnings[0];
    EXPECT_NE(st->warnings[0].find(b.says), std::string::npos) << st->warnings[0];
  }
  std::ofstream(img, std::ios::binary) << saved;
  ExtractOptions m = Options("bad0", 1);
  st = ExtractCrops(*ds_, plan_, m, nullptr);
  ASSERT_TRUE(st.ok()) << st.status().ToString();
  EXPECT_EQ(st->written, in_view);
  EXPECT_EQ(st->skipped_views, 0);
  EXPECT_EQ(st->written + st->skipped, static_cast<int64_t>(plan_.size()));
  ExtractOptions q = Options("q");
  q.jpeg_quality = 0;
  EXPECT_EQ(ExtractCrops(*ds_, plan_, q, nullptr).status().code(), StatusCode::kInvalidArgument);
}

}  // namespace
}  // namespace visa::extract

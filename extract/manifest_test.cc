// The one manifest reader's rule (extract/manifest.h) on real files: blank lines skipped, a bad
// line named path:line with what to do and handed to the caller, a torn last line dropped and
// reported, a parsable last line without its newline kept, an over-long line refused unread,
// image paths that leave the manifest's directory refused, a missing file NOT_FOUND.
#include "extract/manifest.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "core/record_json.h"
#include "tests/tooling/subprocess.h"

namespace visa::extract {
namespace {

namespace fs = std::filesystem;

CropRecord Crop(int i) {
  CropRecord r;
  r.audit_key = "key-" + std::to_string(i);
  r.image_path = "crops/key-" + std::to_string(i) + ".jpg";
  return r;
}

struct Read {
  Status status;
  std::vector<std::pair<std::string, int64_t>> records;  // key, line
  std::vector<std::string> bad;
  ManifestEnd end;
};

Read ReadAll(const std::string& path) {
  Read r;
  r.status = ReadManifest(
      path,
      [&r](CropRecord c, int64_t line) {
        r.records.emplace_back(c.audit_key, line);
        return Status::Ok();
      },
      [&r](const Status& bad) {
        EXPECT_EQ(bad.code(), StatusCode::kDataLoss);
        r.bad.push_back(bad.message());
        return Status::Ok();
      },
      &r.end);
  return r;
}

class ManifestTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = testing::MakeTempDir("manifest");
    path_ = dir_ + "/manifest.jsonl";
  }
  void TearDown() override { fs::remove_all(dir_); }
  void Write(const std::string& text) { std::ofstream(path_, std::ios::binary) << text; }
  std::string dir_, path_;
};

TEST_F(ManifestTest, BadLinesAreNamedAndSkippedATornLastLineIsDropped) {
  const std::string torn = CropRecordToJsonLine(Crop(3)).substr(0, 30);
  Write(CropRecordToJsonLine(Crop(0)) + "\n" + "   \n" + "{not json}\n" +
        CropRecordToJsonLine(Crop(1)) + "\n\n" + CropRecordToJsonLine(Crop(2)) + "\n" + torn);
  Read r = ReadAll(path_);
  ASSERT_TRUE(r.status.ok()) << r.status.ToString();
  ASSERT_EQ(r.records.size(), 3u);
  EXPECT_EQ(r.records[0], std::make_pair(std::string("key-0"), int64_t{1}));
  EXPECT_EQ(r.records[1], std::make_pair(std::string("key-1"), int64_t{4}));
  EXPECT_EQ(r.records[2], std::make_pair(std::string("key-2"), int64_t{6}));
  ASSERT_EQ(r.bad.size(), 1u);
  EXPECT_EQ(r.bad[0].rfind(path_ + ":3: ", 0), 0u) << r.bad[0];
  EXPECT_NE(r.bad[0].find("fix or delete this line and rerun the command"), std::string::npos);
  EXPECT_EQ(r.end.torn_line, 7);
  EXPECT_EQ(r.end.torn.rfind(path_ + ":7: the last line is cut short", 0), 0u) << r.end.torn;
  EXPECT_EQ(r.end.valid_bytes, fs::file_size(path_) - torn.size());
  // The whole-file form stops at the bad line.
  StatusOr<std::vector<CropRecord>> all = ReadManifest(path_);
  EXPECT_EQ(all.status().code(), StatusCode::kDataLoss);
  EXPECT_NE(all.status().message().find(":3: "), std::string::npos);
}

// The bar's count: every non-blank line (records, bad lines and a torn last line), none
// parsed; one more than ReadManifest's records and bad lines exactly when a line is torn.
TEST_F(ManifestTest, CountManifestLinesCountsTheNonBlankLinesUnparsed) {
  const std::string torn = CropRecordToJsonLine(Crop(3)).substr(0, 30);
  const std::string body = CropRecordToJsonLine(Crop(0)) + "\n" + " \t\r\n" + "{not json}\n" +
                           CropRecordToJsonLine(Crop(1)) + "\n\n" + CropRecordToJsonLine(Crop(2)) +
                           "\n";
  Write(body + torn);
  StatusOr<int64_t> n = CountManifestLines(path_);
  ASSERT_TRUE(n.ok()) << n.status().ToString();
  Read r = ReadAll(path_);
  EXPECT_EQ(*n, 5);
  EXPECT_EQ(*n, static_cast<int64_t>(r.records.size() + r.bad.size()) + 1);
  Write(body);  // no torn line: the counts agree
  EXPECT_EQ(*CountManifestLines(path_), 4);
  // A line longer than the read buffer counts once.
  Write(std::string(200000, 'x') + "\n" + body);
  EXPECT_EQ(*CountManifestLines(path_), 5);
  EXPECT_EQ(CountManifestLines(dir_ + "/none.jsonl").status().code(), StatusCode::kNotFound);
}

TEST_F(ManifestTest, ABadLastLineThatParsesIsBadNotTorn) {
  CropRecord out = Crop(1);
  out.image_path = "../outside.jpg";
  Write(CropRecordToJsonLine(Crop(0)) + "\n" + CropRecordToJsonLine(out) + "\n");
  Read r = ReadAll(path_);
  ASSERT_TRUE(r.status.ok());
  EXPECT_EQ(r.records.size(), 1u);
  ASSERT_EQ(r.bad.size(), 1u);
  EXPECT_NE(r.bad[0].find(":2: image_path: '../outside.jpg' leaves its root"), std::string::npos)
      << r.bad[0];
  EXPECT_EQ(r.end.torn_line, 0);
}

TEST_F(ManifestTest, ALastRecordWithoutItsNewlineIsKept) {
  Write(CropRecordToJsonLine(Crop(0)) + "\n" + CropRecordToJsonLine(Crop(1)));
  Read r = ReadAll(path_);
  ASSERT_TRUE(r.status.ok());
  EXPECT_EQ(r.records.size(), 2u);
  EXPECT_TRUE(r.bad.empty());
  EXPECT_EQ(r.end.torn_line, 0);
  EXPECT_EQ(r.end.valid_bytes, fs::file_size(path_));
}

TEST_F(ManifestTest, AnOverLongLineIsBadAndTheReadGoesOn) {
  Write(std::string(kMaxManifestLineBytes + 10, 'x') + "\n" + CropRecordToJsonLine(Crop(0)) + "\n");
  Read r = ReadAll(path_);
  ASSERT_TRUE(r.status.ok());
  ASSERT_EQ(r.bad.size(), 1u);
  EXPECT_NE(r.bad[0].find(":1: a line of over 1048576 bytes"), std::string::npos) << r.bad[0];
  ASSERT_EQ(r.records.size(), 1u);
  EXPECT_EQ(r.records[0].second, 2);
}

TEST_F(ManifestTest, AMissingFileIsNotFoundAndEmptyForTheWholeFileForm) {
  Read r = ReadAll(dir_ + "/absent.jsonl");
  EXPECT_EQ(r.status.code(), StatusCode::kNotFound);
  StatusOr<std::vector<CropRecord>> all = ReadManifest(dir_ + "/absent.jsonl");
  ASSERT_TRUE(all.ok());
  EXPECT_TRUE(all->empty());
}

TEST_F(ManifestTest, ACallbackErrorStopsTheRead) {
  Write(CropRecordToJsonLine(Crop(0)) + "\n" + CropRecordToJsonLine(Crop(1)) + "\n");
  int seen = 0;
  Status s = ReadManifest(
      path_,
      [&seen](CropRecord, int64_t) {
        ++seen;
        return Status::Cancelled("stop");
      },
      [](const Status& bad) { return bad; });
  EXPECT_EQ(s.code(), StatusCode::kCancelled);
  EXPECT_EQ(seen, 1);
}

}  // namespace
}  // namespace visa::extract

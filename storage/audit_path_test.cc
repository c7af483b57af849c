#include "storage/audit_path.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>

namespace visa::storage {
namespace {

namespace fs = std::filesystem;

class AuditPathTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("visa_audit_path_" + std::to_string(::getpid()));
    fs::remove_all(dir_);
    fs::create_directories(dir_ / "bank");
    fs::create_directories(dir_ / "crops");
    fs::create_directories(dir_ / "empty");
    std::ofstream(dir_ / "bank" / "shard-00000-of-00001.sqlite", std::ios::binary)
        << std::string("SQLite format 3\0", 16);
    std::ofstream(dir_ / "crops" / "manifest.jsonl")
        << "\n{\"audit_key\": \"k\", \"image_path\": \"k.jpg\"}\n";
    std::ofstream(dir_ / "audits.jsonl") << "{\"crop\": {\"audit_key\": \"k\"}, \"status\": "
                                            "\"valid\"}\n";
    std::ofstream(dir_ / "notes.txt") << "hello\n";
  }
  void TearDown() override { fs::remove_all(dir_); }
  std::string P(const std::string& rel) const { return (dir_ / rel).string(); }
  fs::path dir_;
};

TEST_F(AuditPathTest, ClassifiesEveryKind) {
  EXPECT_EQ(ClassifyAuditPath(P("nothing")), AuditPathKind::kMissing);
  EXPECT_EQ(ClassifyAuditPath(P("bank")), AuditPathKind::kBankDirectory);
  EXPECT_EQ(ClassifyAuditPath(P("crops")), AuditPathKind::kCropDirectory);
  EXPECT_EQ(ClassifyAuditPath(P("empty")), AuditPathKind::kOtherDirectory);
  EXPECT_EQ(ClassifyAuditPath(P("bank/shard-00000-of-00001.sqlite")), AuditPathKind::kShardFile);
  EXPECT_EQ(ClassifyAuditPath(P("crops/manifest.jsonl")), AuditPathKind::kCropManifest);
  EXPECT_EQ(ClassifyAuditPath(P("audits.jsonl")), AuditPathKind::kAuditExport);
  EXPECT_EQ(ClassifyAuditPath(P("notes.txt")), AuditPathKind::kOtherFile);
}

TEST_F(AuditPathTest, CheckForABankNamesTheOtherKinds) {
  EXPECT_TRUE(CheckAuditPath(P("bank"), AuditPathKind::kBankDirectory).ok());
  Status s = CheckAuditPath(P("audits.jsonl"), AuditPathKind::kBankDirectory);
  EXPECT_NE(s.message().find("an audit export"), std::string::npos);
  EXPECT_NE(s.message().find("from_jsonl"), std::string::npos);
  s = CheckAuditPath(P("bank/shard-00000-of-00001.sqlite"), AuditPathKind::kBankDirectory);
  EXPECT_NE(s.message().find("open its directory"), std::string::npos);
  s = CheckAuditPath(P("empty"), AuditPathKind::kBankDirectory);
  EXPECT_NE(s.message().find("without bank shards"), std::string::npos);
  EXPECT_EQ(CheckAuditPath(P("nothing"), AuditPathKind::kBankDirectory).code(),
            StatusCode::kNotFound);
}

}  // namespace
}  // namespace visa::storage

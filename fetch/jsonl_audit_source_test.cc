#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>

#include "fetch/audit_source.h"

namespace visa::fetch {
namespace {

namespace fs = std::filesystem;

// The export reader checks its path first (storage/audit_path.h): a bank or a crop manifest
// given as an export is refused saying what it is and what to open.
TEST(JsonlAuditSourcePathTest, TheExportReaderRefusesABankAndSaysWhatToOpen) {
  const fs::path dir =
      fs::temp_directory_path() / ("visa_export_path_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir / "bank");
  fs::create_directories(dir / "crops");
  std::ofstream(dir / "bank" / "shard-00000-of-00001.sqlite", std::ios::binary)
      << std::string("SQLite format 3\0", 16);
  std::ofstream(dir / "crops" / "manifest.jsonl")
      << "{\"audit_key\": \"k\", \"image_path\": \"k.jpg\"}\n";
  std::ofstream(dir / "audits.jsonl")
      << "{\"crop\": {\"audit_key\": \"k\"}, \"status\": \"valid\"}\n";
  std::ofstream(dir / "notes.txt") << "hello\n";
  const auto P = [&](const std::string& rel) { return (dir / rel).string(); };

  StatusOr<std::unique_ptr<JsonlAuditSource>> s = JsonlAuditSource::Open(P("bank"));
  ASSERT_FALSE(s.ok());
  EXPECT_EQ(s.status().code(), StatusCode::kInvalidArgument);
  EXPECT_NE(s.status().message().find("is an audit bank directory"), std::string::npos);
  EXPECT_NE(s.status().message().find("from_bank"), std::string::npos);
  s = JsonlAuditSource::Open(P("crops/manifest.jsonl"));
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.status().message().find("crop manifest"), std::string::npos);
  EXPECT_EQ(JsonlAuditSource::Open(P("nothing")).status().code(), StatusCode::kNotFound);
  EXPECT_TRUE(JsonlAuditSource::Open(P("audits.jsonl")).ok());
  // A file of another kind reaches the reader, which names its bad line.
  StatusOr<std::unique_ptr<JsonlAuditSource>> t = JsonlAuditSource::Open(P("notes.txt"));
  ASSERT_FALSE(t.ok());
  EXPECT_NE(t.status().message().find("notes.txt:1"), std::string::npos) << t.status().message();
  fs::remove_all(dir);
}

}  // namespace
}  // namespace visa::fetch

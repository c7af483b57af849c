// `visa export`, `visa import`, `visa merge` and `visa check` as a user runs them.
#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <csignal>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <thread>

#include "core/record_json.h"
#include "storage/bank.h"
#include "storage/sample_records.h"
#include "storage/spoiled_record.h"
#include "tests/tooling/subprocess.h"

namespace {

using visa::storage::Bank;
using visa::storage::BankOptions;
using visa::testing::MakeTempDir;
using visa::testing::ReadFile;
using visa::testing::RunProcess;

void MakeBank(const std::string& dir, uint32_t shards, int first, int n) {
  BankOptions o;
  o.create_shards = shards;
  auto b = Bank::Open(dir, o);
  ASSERT_TRUE(b.ok()) << b.status().ToString();
  std::vector<visa::AuditRecord> recs;
  for (int i = first; i < first + n; ++i) recs.push_back(visa::storage::SampleAudit(1, i));
  ASSERT_TRUE((*b)->CommitAudits(recs).ok());
}

// A JSONL file of one record.
void WriteRecordFile(const std::string& path, const visa::AuditRecord& r) {
  std::FILE* f = std::fopen(path.c_str(), "w");
  ASSERT_NE(f, nullptr) << path;
  std::fputs((visa::AuditRecordToJsonLine(r) + "\n").c_str(), f);
  std::fclose(f);
}

TEST(BankCliTest, ExportImportExportIsByteIdentical) {
  std::string root = MakeTempDir("bank_cli_roundtrip");
  MakeBank(root + "/a", 4, 0, 500);
  auto e1 = RunProcess({VISA_BIN, "export", "--bank", root + "/a", "--out", root + "/one.jsonl"});
  ASSERT_EQ(e1.exit_code, 0) << e1.err;
  EXPECT_NE(e1.err.find("500 audits written"), std::string::npos) << e1.err;
  EXPECT_NE(e1.err.find("export: 500/500"), std::string::npos) << e1.err;  // progress line
  auto i1 = RunProcess({VISA_BIN, "import", "--bank", root + "/b", "--in", root + "/one.jsonl",
                        "--bank-shards", "2", "--batch", "64"});
  ASSERT_EQ(i1.exit_code, 0) << i1.err;
  EXPECT_NE(i1.err.find("500 records: 500 new"), std::string::npos) << i1.err;
  auto e2 = RunProcess({VISA_BIN, "export", "--bank", root + "/b", "--out", "-"});
  ASSERT_EQ(e2.exit_code, 0) << e2.err;
  std::string one = ReadFile(root + "/one.jsonl");
  EXPECT_EQ(e2.out, one);
  EXPECT_EQ(std::count(one.begin(), one.end(), '\n'), 500);
  // Importing the same file again is a no-op.
  auto i2 = RunProcess({VISA_BIN, "import", "--bank", root + "/b", "--in", root + "/one.jsonl"});
  ASSERT_EQ(i2.exit_code, 0) << i2.err;
  EXPECT_NE(i2.err.find("0 new, 0 replaced an older or invalid audit, 500 kept"), std::string::npos)
      << i2.err;
  // A filtered export.
  auto f = RunProcess({VISA_BIN, "export", "--bank", root + "/a", "--out", "-", "--class", "car"});
  ASSERT_EQ(f.exit_code, 0) << f.err;
  EXPECT_GT(f.out.size(), 0u);
  EXPECT_LT(f.out.size(), one.size());
}

// A record past the readers' limits is refused by `visa import` (nothing else can read it
// back), and so is another image under a stored key unless --replace-images; one that does not
// decode (a damaged row, an older version's record) is found by
// `visa check`, named with its key, and `visa merge --salvage` copies the rest.
TEST(BankCliTest, ImportRefusesWhatNoReaderTakesAndCheckNamesAnUndecodableRecord) {
  std::string root = MakeTempDir("bank_cli_limits");
  MakeBank(root + "/a", 2, 0, 10);
  visa::AuditRecord confused = visa::storage::SampleAudit(1, 20);
  confused.audit.confusions =
      std::vector<visa::Confusion>(65, visa::Confusion{visa::ObjectClass::kCar, 0.01});
  WriteRecordFile(root + "/confused.jsonl", confused);
  auto imp =
      RunProcess({VISA_BIN, "import", "--bank", root + "/a", "--in", root + "/confused.jsonl"});
  EXPECT_EQ(imp.exit_code, 1);
  EXPECT_NE(
      imp.err.find("confused.jsonl:1: audit.possible_confusions: 65 entries, the limit is 64"),
      std::string::npos)
      << imp.err;
  // Another image under a stored key: refused unless asked.
  visa::AuditRecord moved = visa::storage::SampleAudit(1, 5);
  moved.crop.image_hash = "0123456789abcdef";
  moved.completed_unix_ms += 1000;
  WriteRecordFile(root + "/moved.jsonl", moved);
  auto moved_refused =
      RunProcess({VISA_BIN, "import", "--bank", root + "/a", "--in", root + "/moved.jsonl"});
  EXPECT_EQ(moved_refused.exit_code, 1);
  EXPECT_NE(moved_refused.err.find("key '" + moved.key() + "' is stored with image"),
            std::string::npos)
      << moved_refused.err;
  EXPECT_NE(moved_refused.err.find("--replace-images"), std::string::npos) << moved_refused.err;
  auto moved_taken = RunProcess({VISA_BIN, "import", "--bank", root + "/a", "--in",
                                 root + "/moved.jsonl", "--replace-images"});
  EXPECT_EQ(moved_taken.exit_code, 0) << moved_taken.err;
  EXPECT_NE(moved_taken.err.find("1 replaced"), std::string::npos) << moved_taken.err;

  auto sound = RunProcess({VISA_BIN, "check", "--bank", root + "/a"});
  EXPECT_EQ(sound.exit_code, 0) << sound.err;
  EXPECT_NE(sound.err.find("all 2 shards sound, all 10 records read back"), std::string::npos)
      << sound.err;
  EXPECT_EQ(sound.err.find("bank-manifest.json"), std::string::npos) << sound.err;
  // Without its manifest (a bank made before manifests) the bank is sound, with a warning
  // naming the command that writes it; that command does, and the warning is gone.
  std::filesystem::copy(root + "/a", root + "/old");
  ASSERT_TRUE(std::filesystem::remove(root + "/old/bank-manifest.json"));
  auto old = RunProcess({VISA_BIN, "check", "--bank", root + "/old", "--json"});
  EXPECT_EQ(old.exit_code, 0) << old.err;
  EXPECT_NE(old.err.find("visa check: warning: no " + root + "/old/bank-manifest.json"),
            std::string::npos)
      << old.err;
  EXPECT_EQ(nlohmann::json::parse(old.out).value("manifest", true), false) << old.out;
  auto upgrade = RunProcess({VISA_BIN, "import", "--bank", root + "/old", "--in", "/dev/null"});
  EXPECT_EQ(upgrade.exit_code, 0) << upgrade.err;
  auto upgraded = RunProcess({VISA_BIN, "check", "--bank", root + "/old", "--json"});
  EXPECT_EQ(upgraded.exit_code, 0) << upgraded.err;
  EXPECT_EQ(upgraded.err.find("warning"), std::string::npos) << upgraded.err;
  EXPECT_EQ(nlohmann::json::parse(upgraded.out).value("manifest", false), true) << upgraded.out;

  const std::string bad = visa::storage::SampleAudit(1, 3).key();
  visa::Status spoiled = visa::storage::SpoilStoredAudit(root + "/a", 2, bad);
  ASSERT_TRUE(spoiled.ok()) << spoiled.ToString();
  auto check = RunProcess({VISA_BIN, "check", "--bank", root + "/a"});
  EXPECT_EQ(check.exit_code, 1) << check.err;
  EXPECT_NE(check.err.find("audit '" + bad + "': undecodable"), std::string::npos) << check.err;
  EXPECT_NE(check.err.find("0 of 2 shards are not sound, 1 of 10 records are not"),
            std::string::npos)
      << check.err;
  EXPECT_NE(check.err.find("visa merge --salvage"), std::string::npos) << check.err;
  auto merged = RunProcess(
      {VISA_BIN, "merge", "--salvage", "--out", root + "/m", "--bank-shards", "1", root + "/a"});
  EXPECT_EQ(merged.exit_code, 0) << merged.err;
  EXPECT_NE(merged.err.find("left out: audit '" + bad + "'"), std::string::npos) << merged.err;
  EXPECT_NE(merged.err.find("holds 9 audits"), std::string::npos) << merged.err;
}

// `visa stats` read every record for the generation cost and failed whole on one that does not
// decode: it reports the tables, counts that record and names it.
TEST(BankCliTest, StatsReportsABankHoldingAnUndecodableRecordAndNamesIt) {
  std::string root = MakeTempDir("bank_cli_stats_spoiled");
  MakeBank(root + "/a", 2, 0, 10);
  const std::string bad = visa::storage::SampleAudit(1, 4).key();
  ASSERT_TRUE(visa::storage::SpoilStoredAudit(root + "/a", 2, bad).ok());
  {
    BankOptions o;
    o.read_only = true;
    auto b = Bank::Open(root + "/a", o);
    ASSERT_TRUE(b.ok()) << b.status().ToString();
    auto stats = (*b)->Stats();  // what GetStats serves: the columns, no blob
    ASSERT_TRUE(stats.ok()) << stats.status().ToString();
    EXPECT_EQ(stats->done, 10);
  }
  auto text = RunProcess({VISA_BIN, "stats", "--bank", root + "/a"});
  EXPECT_EQ(text.exit_code, 0) << text.err;
  EXPECT_NE(text.out.find("Generation cost"), std::string::npos) << text.out;
  EXPECT_NE(text.out.find("unreadable records          1"), std::string::npos) << text.out;
  EXPECT_NE(text.err.find("warning: 1 record does not decode"), std::string::npos) << text.err;
  EXPECT_NE(text.err.find("'" + bad + "'"), std::string::npos) << text.err;
  EXPECT_NE(text.err.find("visa check --bank " + root + "/a"), std::string::npos) << text.err;
  auto json = RunProcess({VISA_BIN, "stats", "--bank", root + "/a", "--json"});
  EXPECT_EQ(json.exit_code, 0) << json.err;
  EXPECT_NE(json.out.find("\"unreadable_records\": 1"), std::string::npos) << json.out;
}

TEST(BankCliTest, MergeReportsWhereRecordsCameFrom) {
  std::string root = MakeTempDir("bank_cli_merge");
  MakeBank(root + "/a", 2, 0, 100);
  MakeBank(root + "/b", 3, 50, 100);
  auto m = RunProcess(
      {VISA_BIN, "merge", "--out", root + "/m", "--bank-shards", "5", root + "/a", root + "/b"});
  ASSERT_EQ(m.exit_code, 0) << m.err;
  EXPECT_NE(m.err.find(root + "/a (2 shards): 100 read, 100 new"), std::string::npos) << m.err;
  EXPECT_NE(m.err.find(root + "/b (3 shards): 100 read, 50 new"), std::string::npos) << m.err;
  EXPECT_NE(m.err.find("(5 shards) holds 150 audits"), std::string::npos) << m.err;
  EXPECT_TRUE(std::filesystem::exists(root + "/m/shard-00004-of-00005.sqlite"));
}

TEST(BankCliTest, InterruptedImportKeepsItsBatchesAndResumes) {
  std::string root = MakeTempDir("bank_cli_interrupt");
  const int n = 6000;
  {
    std::FILE* f = std::fopen((root + "/big.jsonl").c_str(), "w");
    for (int i = 0; i < n; ++i) {
      std::string line = visa::AuditRecordToJsonLine(visa::storage::SampleAudit(2, i)) + "\n";
      std::fputs(line.c_str(), f);
    }
    std::fclose(f);
  }
  auto child =
      visa::testing::Child::Start({VISA_BIN, "import", "--bank", root + "/b", "--in",
                                   root + "/big.jsonl", "--bank-shards", "2", "--batch", "200"},
                                  root + "/import.log");
  // Interrupt once the first batches are in (the bank exists and holds audits).
  BankOptions ro;
  ro.read_only = true;
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(60);
  while (std::chrono::steady_clock::now() < deadline && child.running()) {
    if (visa::storage::BankExists(root + "/b")) {
      auto b = Bank::Open(root + "/b", ro);
      if (b.ok() && *(*b)->CountAudits() > 0) break;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  child.Kill(SIGINT);
  int rc = child.Wait();
  int64_t after_interrupt = *(*Bank::Open(root + "/b", ro))->CountAudits();
  if (rc == 130) {
    EXPECT_NE(ReadFile(root + "/import.log").find("rerun to continue"), std::string::npos);
    EXPECT_LT(after_interrupt, n);
    EXPECT_EQ(after_interrupt % 200, 0) << "stopped between batches";
  } else {
    EXPECT_EQ(rc, 0) << ReadFile(root + "/import.log");  // finished before the signal came
  }
  auto rerun = RunProcess({VISA_BIN, "import", "--bank", root + "/b", "--in", root + "/big.jsonl"});
  ASSERT_EQ(rerun.exit_code, 0) << rerun.err;
  EXPECT_NE(rerun.err.find(std::to_string(n - after_interrupt) + " new"), std::string::npos)
      << rerun.err;
  EXPECT_EQ(*(*Bank::Open(root + "/b", ro))->CountAudits(), n);
}

TEST(BankCliTest, BadInputIsNamedAndExitsNonZero) {
  std::string root = MakeTempDir("bank_cli_bad");
  MakeBank(root + "/a", 2, 0, 10);
  auto no_bank = RunProcess({VISA_BIN, "export", "--bank", root + "/none", "--out", "-"});
  EXPECT_EQ(no_bank.exit_code, 1);
  EXPECT_NE(no_bank.err.find("--bank " + root + "/none"), std::string::npos) << no_bank.err;
  auto bad_status =
      RunProcess({VISA_BIN, "export", "--bank", root + "/a", "--out", "-", "--status", "great"});
  EXPECT_EQ(bad_status.exit_code, 2);
  EXPECT_NE(bad_status.err.find("--status: 'great'"), std::string::npos) << bad_status.err;
  auto no_out = RunProcess({VISA_BIN, "export", "--bank", root + "/a"});
  EXPECT_EQ(no_out.exit_code, 2);
  EXPECT_NE(no_out.err.find("--out"), std::string::npos) << no_out.err;

  {
    std::FILE* f = std::fopen((root + "/bad.jsonl").c_str(), "w");
    std::fputs("{\"audit_key\": \"x\"}\n", f);
    std::fclose(f);
  }
  auto bad_line =
      RunProcess({VISA_BIN, "import", "--bank", root + "/a", "--in", root + "/bad.jsonl"});
  EXPECT_EQ(bad_line.exit_code, 1);
  EXPECT_NE(bad_line.err.find(root + "/bad.jsonl:1: crop: missing"), std::string::npos)
      << bad_line.err;
  auto missing_file =
      RunProcess({VISA_BIN, "import", "--bank", root + "/a", "--in", root + "/nope.jsonl"});
  EXPECT_EQ(missing_file.exit_code, 1);
  EXPECT_NE(missing_file.err.find("--in " + root + "/nope.jsonl"), std::string::npos);
  auto create_without_shards =
      RunProcess({VISA_BIN, "import", "--bank", root + "/new", "--in", root + "/bad.jsonl"});
  EXPECT_EQ(create_without_shards.exit_code, 2);
  EXPECT_NE(create_without_shards.err.find("pass --bank-shards N"), std::string::npos);
  auto mismatch =
      RunProcess({VISA_BIN, "merge", "--out", root + "/a", "--bank-shards", "3", root + "/a"});
  EXPECT_EQ(mismatch.exit_code, 1);
  EXPECT_NE(mismatch.err.find("has 2 shards, not 3"), std::string::npos) << mismatch.err;
  auto self = RunProcess({VISA_BIN, "merge", "--out", root + "/a", root + "/a"});
  EXPECT_EQ(self.exit_code, 1);
  EXPECT_NE(self.err.find("is the output bank"), std::string::npos) << self.err;
  // Nothing stored was lost by any of this.
  BankOptions ro;
  ro.read_only = true;
  EXPECT_EQ(*(*Bank::Open(root + "/a", ro))->CountAudits(), 10);
  for (const char* cmd : {"export", "import", "merge"}) {
    auto h = RunProcess({VISA_BIN, cmd, "--help"});
    EXPECT_EQ(h.exit_code, 0);
    EXPECT_NE(h.out.find("Example:"), std::string::npos) << cmd;
  }
}

}  // namespace

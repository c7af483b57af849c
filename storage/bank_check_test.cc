// CheckBank on real shard files: a sound bank is sound with every record counted; a record
// that does not decode and a damaged page are each found and named while every other record is
// still read; a stop request ends it as cancelled.
#include "storage/bank_check.h"

#include <gtest/gtest.h>

#include <cstdio>
#include <memory>
#include <string>
#include <vector>

#include "storage/sample_records.h"
#include "storage/shard_files.h"
#include "storage/spoiled_record.h"
#include "storage/test_bank.h"
#include "tests/tooling/counting_job.h"
#include "tests/tooling/subprocess.h"

namespace visa::storage {
namespace {

constexpr uint32_t kShards = 2;
constexpr int kAudits = 120;

std::string MakeCheckedBank() {
  return MakeSampleBank(visa::testing::MakeTempDir("bank_check"), kShards, 7, kAudits);
}

std::unique_ptr<Bank> OpenToCheck(const std::string& dir) {
  BankOptions o;
  o.read_only = true;
  o.salvage = true;
  return OpenTestBank(dir, o);
}

TEST(BankCheckTest, ASoundBankIsSoundWithEveryRecordReadAndEveryShardCounted) {
  const std::string dir = MakeCheckedBank();
  std::unique_ptr<Bank> bank = OpenToCheck(dir);
  ASSERT_NE(bank, nullptr);
  visa::testing::CountingJob job;
  BankCheckOptions o;
  o.job = &job;
  StatusOr<BankCheckReport> r = CheckBank(*bank, o);
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  EXPECT_TRUE(r->sound());
  EXPECT_EQ(r->shards, kShards);
  EXPECT_EQ(r->records, kAudits);
  EXPECT_EQ(r->bad_records, 0);
  EXPECT_EQ(job.total(), kShards);
  EXPECT_EQ(job.done(), kShards);
}

// A bank made before manifests (here: its manifest removed) is sound, and the report says it
// has none; a bank made now has one.
TEST(BankCheckTest, TheReportSaysWhetherTheBankManifestIsThere) {
  const std::string dir = MakeCheckedBank();
  {
    std::unique_ptr<Bank> bank = OpenToCheck(dir);
    ASSERT_NE(bank, nullptr);
    StatusOr<BankCheckReport> r = CheckBank(*bank, {});
    ASSERT_TRUE(r.ok()) << r.status().ToString();
    EXPECT_TRUE(r->manifest);
    EXPECT_EQ(r->manifest_path, dir + "/bank-manifest.json");
  }
  ASSERT_EQ(std::remove((dir + "/bank-manifest.json").c_str()), 0);
  std::unique_ptr<Bank> bank = OpenToCheck(dir);
  ASSERT_NE(bank, nullptr);
  StatusOr<BankCheckReport> r = CheckBank(*bank, {});
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  EXPECT_FALSE(r->manifest);
  EXPECT_TRUE(r->sound());
  EXPECT_EQ(r->records, kAudits);
}

TEST(BankCheckTest, AnUndecodableRecordIsNamedAndEveryOtherRecordStillRead) {
  const std::string dir = MakeCheckedBank();
  const std::string key = SampleAudit(7, 3).key();
  ASSERT_TRUE(SpoilStoredAudit(dir, kShards, key).ok());
  std::unique_ptr<Bank> bank = OpenToCheck(dir);
  ASSERT_NE(bank, nullptr);
  StatusOr<BankCheckReport> r = CheckBank(*bank, {});
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  EXPECT_FALSE(r->sound());
  EXPECT_EQ(r->bad_shards, 0u);
  EXPECT_EQ(r->bad_records, 1);
  EXPECT_EQ(r->records, kAudits - 1);
  ASSERT_EQ(r->problems.size(), 1u);
  EXPECT_NE(r->problems[0].find(key), std::string::npos) << r->problems[0];
}

TEST(BankCheckTest, ADamagedPageIsCountedAsLostAndTheRestIsRead) {
  const std::string dir = MakeCheckedBank();
  StatusOr<DamagedPage> page =
      OverwriteItemsPage(dir + "/" + internal::ShardFileName(0, kShards), 800);
  ASSERT_TRUE(page.ok()) << page.status().ToString();
  std::unique_ptr<Bank> bank = OpenToCheck(dir);
  ASSERT_NE(bank, nullptr);
  StatusOr<BankCheckReport> r = CheckBank(*bank, {});
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  EXPECT_FALSE(r->sound());
  EXPECT_GE(r->bad_shards, 1u) << "the integrity check names the damaged shard";
  EXPECT_EQ(r->lost, page->cells);
  EXPECT_EQ(r->records, kAudits - page->cells);
}

TEST(BankCheckTest, AStopRequestEndsItAsCancelled) {
  const std::string dir = MakeCheckedBank();
  std::unique_ptr<Bank> bank = OpenToCheck(dir);
  ASSERT_NE(bank, nullptr);
  visa::testing::CountingJob job(/*stop_at_poll=*/1);
  BankCheckOptions o;
  o.job = &job;
  StatusOr<BankCheckReport> r = CheckBank(*bank, o);
  EXPECT_EQ(r.status().code(), StatusCode::kCancelled);
}

}  // namespace
}  // namespace visa::storage

// Power loss, simulated below SQLite (storage/power_cut_vfs.h): after the cut, the shard files
// hold only what SQLite had synced. With Durability::kFull every commit that returned is still
// there; with kNormal the commits since the last checkpoint roll back, and the bank is intact.
#include <gtest/gtest.h>

#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

#include "storage/bank.h"
#include "storage/power_cut_vfs.h"
#include "storage/sample_records.h"
#include "tests/tooling/subprocess.h"

namespace visa::storage {
namespace {

using visa::testing::MakeTempDir;

constexpr uint32_t kShards = 3;
constexpr int kBaseline = 40;  // committed, then the bank is closed cleanly
constexpr int kBatches = 12;   // committed after Arm(), then the power is cut
constexpr int kBatchSize = 25;

std::vector<AuditRecord> Batch(int first, int n) {
  std::vector<AuditRecord> v;
  for (int i = first; i < first + n; ++i) v.push_back(SampleAudit(/*seed=*/9, i));
  return v;
}

std::vector<std::string> KeysOf(const std::vector<AuditRecord>& recs) {
  std::vector<std::string> keys;
  for (const AuditRecord& r : recs) keys.push_back(r.key());
  return keys;
}

struct AfterCut {
  int64_t baseline_found = 0;
  int64_t committed_found = 0;
  int files_rolled_back = 0;
  bool intact = false;
};

// Creates a bank with kBaseline audits (closed cleanly), reopens it with `durability`, commits
// kBatches batches, cuts the power, and reads back what survived.
AfterCut CommitThenCutPower(Durability durability) {
  const std::string dir = MakeTempDir("bank_power_cut");
  const std::vector<AuditRecord> baseline = Batch(0, kBaseline);
  std::vector<AuditRecord> committed;
  AfterCut out;
  {
    BankOptions o;
    o.create_shards = kShards;
    o.durability = durability;
    auto bank = Bank::Open(dir, o);
    EXPECT_TRUE(bank.ok()) << bank.status().ToString();
    if (!bank.ok()) return out;
    EXPECT_TRUE((*bank)->CommitAudits(baseline).ok());
  }
  {
    PowerCutVfs vfs;
    vfs.Arm();
    {
      BankOptions o;
      o.durability = durability;
      auto bank = Bank::Open(dir, o);
      EXPECT_TRUE(bank.ok()) << bank.status().ToString();
      if (!bank.ok()) return out;
      for (int b = 0; b < kBatches; ++b) {
        std::vector<AuditRecord> batch = Batch(kBaseline + b * kBatchSize, kBatchSize);
        Status s = (*bank)->CommitAudits(batch);
        EXPECT_TRUE(s.ok()) << s.ToString();
        if (s.ok()) committed.insert(committed.end(), batch.begin(), batch.end());
      }
      vfs.CutPower();
    }  // the connections close on a dead machine: nothing they do reaches the files
    out.files_rolled_back = vfs.RestoreSyncedState();
  }
  BankOptions ro;
  ro.read_only = true;
  auto bank = Bank::Open(dir, ro);
  EXPECT_TRUE(bank.ok()) << bank.status().ToString();
  if (!bank.ok()) return out;
  out.intact = (*bank)->CheckIntegrity().ok();
  auto base = (*bank)->BatchGet(KeysOf(baseline));
  auto got = (*bank)->BatchGet(KeysOf(committed));
  EXPECT_TRUE(base.ok() && got.ok());
  if (base.ok()) out.baseline_found = static_cast<int64_t>(base->found.size());
  if (got.ok()) {
    out.committed_found = static_cast<int64_t>(got->found.size());
    for (size_t i = 0; i < got->found.size(); ++i) {
      EXPECT_EQ(got->found[i], committed[i]) << "a surviving audit reads back changed";
    }
  }
  EXPECT_EQ(static_cast<int64_t>(committed.size()), kBatches * kBatchSize);
  bank->reset();
  std::filesystem::remove_all(dir);
  std::printf("%s: %lld of %d audits committed before the cut survived; %d files rolled back\n",
              durability == Durability::kFull ? "synchronous=FULL" : "synchronous=NORMAL",
              static_cast<long long>(out.committed_found), kBatches * kBatchSize,
              out.files_rolled_back);
  return out;
}

TEST(BankPowerCutTest, FullSyncKeepsEveryCommittedAudit) {
  AfterCut r = CommitThenCutPower(Durability::kFull);
  EXPECT_TRUE(r.intact);
  EXPECT_EQ(r.baseline_found, kBaseline);
  EXPECT_EQ(r.committed_found, kBatches * kBatchSize);
}

// Also shows that the simulated cut loses what was not synced: were the VFS to keep unsynced
// writes, this test would find the commits and fail.
TEST(BankPowerCutTest, NormalSyncRollsBackUnsyncedCommitsAndStaysIntact) {
  AfterCut r = CommitThenCutPower(Durability::kNormal);
  EXPECT_TRUE(r.intact);
  EXPECT_EQ(r.baseline_found, kBaseline) << "what a clean close checkpointed is durable";
  EXPECT_LT(r.committed_found, kBatches * kBatchSize);
  EXPECT_GT(r.files_rolled_back, 0);
}

}  // namespace
}  // namespace visa::storage

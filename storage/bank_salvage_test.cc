// Salvage of a shard with a damaged page (Bank::SalvageAudits, MergeBanks with salvage): the
// rows on the page are lost, counted and named; every other row of the shard is kept. The page
// is overwritten on disk in a real SQLite file, as a torn or misdirected write leaves it.
#include <gtest/gtest.h>

#include <algorithm>
#include <memory>
#include <set>
#include <string>
#include <vector>

#include "core/shard.h"
#include "storage/bank.h"
#include "storage/bank_check.h"
#include "storage/bank_merge.h"
#include "storage/sample_records.h"
#include "storage/shard_files.h"
#include "storage/spoiled_record.h"
#include "storage/test_bank.h"
#include "tests/tooling/subprocess.h"

namespace visa::storage {
namespace {

constexpr uint32_t kShards = 4;
constexpr int kAudits = 160;

// A closed bank of kShards shards holding kAudits audits.
std::string MakeBank() {
  return MakeSampleBank(visa::testing::MakeTempDir("bank_salvage"), kShards, 5, kAudits);
}

TEST(BankSalvageTest, ADamagedPageLosesOnlyItsRowsCountedAndNamedAndTheRestIsKept) {
  const std::string dir = MakeBank();
  const std::string shard = dir + "/" + internal::ShardFileName(1, kShards);
  StatusOr<DamagedPage> page = OverwriteItemsPage(shard, 800);
  ASSERT_TRUE(page.ok()) << page.status().ToString();
  ASSERT_GT(page->cells, 0);

  std::unique_ptr<Bank> merged = OpenTestBank(visa::testing::MakeTempDir("bank_salvage_out"), 2);
  ASSERT_NE(merged, nullptr);
  MergeOptions mo;
  EXPECT_FALSE(MergeBanks({dir}, *merged, mo).ok()) << "without salvage the damage stops it";
  mo.salvage = true;
  StatusOr<int64_t> total = CountAuditsIn({dir}, /*salvage=*/true);
  ASSERT_TRUE(total.ok()) << total.status().ToString();
  EXPECT_EQ(*total, kAudits) << "counted by the shard's index of states";
  auto r = MergeBanks({dir}, *merged, mo);
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  const MergeSourceReport& src = r->sources[0];
  EXPECT_EQ(src.lost_audits, page->cells);
  EXPECT_EQ(*merged->CountAudits(), kAudits - page->cells);
  EXPECT_EQ(src.read, kAudits - page->cells);
  ASSERT_EQ(src.lost_rows.size(), 1u);
  const std::string& m = src.lost_rows[0];
  EXPECT_NE(m.find(shard + ": " + std::to_string(page->cells) + " audits on pages SQLite refuses"),
            std::string::npos)
      << m;
  EXPECT_NE(m.find("malformed"), std::string::npos) << m;
  // Every audit not in the output is named, and each is of the damaged shard.
  int missing = 0;
  for (int i = 0; i < kAudits; ++i) {
    const std::string key = SampleAudit(5, i).key();
    if (merged->GetAudit(key).ok()) continue;
    ++missing;
    EXPECT_EQ(ShardOf(key, kShards), 1u) << key;
    EXPECT_NE(m.find("'" + key + "'"), std::string::npos) << key << " not named in " << m;
  }
  EXPECT_EQ(missing, page->cells);
}

// A shard whose meta page is damaged (its bank id and shard id unreadable) while its audits are
// intact: a salvage reads every audit of it, by its file name, and says it could not check
// whose shard it is; `CheckBank` counts it unsound, and an ordinary open refuses the bank.
TEST(BankSalvageTest, AShardWithAnUnreadableIdentityIsReadByItsNameAndSaidSo) {
  const std::string dir = MakeBank();
  const std::string shard = dir + "/" + internal::ShardFileName(2, kShards);
  StatusOr<DamagedPage> page = OverwriteMetaPage(shard, 800);
  ASSERT_TRUE(page.ok()) << page.status().ToString();
  BankOptions ro;
  ro.read_only = true;
  EXPECT_FALSE(Bank::Open(dir, ro).ok()) << "without salvage the damage stops the open";

  std::unique_ptr<Bank> merged = OpenTestBank(visa::testing::MakeTempDir("bank_salvage_out"), 1);
  ASSERT_NE(merged, nullptr);
  MergeOptions mo;
  mo.salvage = true;
  auto r = MergeBanks({dir}, *merged, mo);
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  const MergeSourceReport& src = r->sources[0];
  EXPECT_TRUE(src.skipped_shards.empty()) << src.skipped_shards[0];
  ASSERT_EQ(src.unverified_shards.size(), 1u);
  EXPECT_NE(src.unverified_shards[0].find(shard + " has an unreadable identity"), std::string::npos)
      << src.unverified_shards[0];
  EXPECT_EQ(src.read, kAudits);
  EXPECT_EQ(*merged->CountAudits(), kAudits);
  for (int i = 0; i < kAudits; ++i) {
    EXPECT_TRUE(merged->GetAudit(SampleAudit(5, i).key()).ok()) << i;
  }

  ro.salvage = true;
  StatusOr<std::unique_ptr<Bank>> bank = Bank::Open(dir, ro);
  ASSERT_TRUE(bank.ok()) << bank.status().ToString();
  StatusOr<BankCheckReport> check = CheckBank(**bank, {});
  ASSERT_TRUE(check.ok()) << check.status().ToString();
  EXPECT_FALSE(check->sound());
  EXPECT_EQ(check->bad_shards, 1u);
  EXPECT_EQ(check->records, kAudits);
  ASSERT_FALSE(check->problems.empty());
  EXPECT_NE(check->problems[0].find(shard + " has an unreadable identity"), std::string::npos)
      << check->problems[0];
}

}  // namespace
}  // namespace visa::storage

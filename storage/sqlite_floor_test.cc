// The insert floor writes what it says: every record once, in the shard the bank would route
// it to, with the bank's packed columns, and the indexes only when asked.
#include "storage/sqlite_floor.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <string>
#include <vector>

#include "core/shard.h"
#include "storage/bank.h"
#include "storage/sample_records.h"
#include "storage/shard_files.h"
#include "storage/sqlite_db.h"
#include "tests/tooling/subprocess.h"

namespace visa::storage {
namespace {

using internal::Connection;
using internal::OpenMode;

std::vector<AuditRecord> Records(int n) {
  std::vector<AuditRecord> v;
  for (int i = 0; i < n; ++i) v.push_back(SampleAudit(/*seed=*/5, i));
  return v;
}

std::unique_ptr<Connection> OpenShard(const std::string& dir, uint32_t i, uint32_t n) {
  auto c = Connection::Open((std::filesystem::path(dir) / internal::ShardFileName(i, n)).string(),
                            OpenMode::kReadOnly, 1000);
  EXPECT_TRUE(c.ok()) << c.status().ToString();
  return c.ok() ? std::move(c).value() : nullptr;
}

TEST(InsertFloorTest, WritesEveryRecordIntoItsShard) {
  const std::string dir = testing::MakeTempDir("sqlite_floor") + "/floor";
  const std::vector<AuditRecord> recs = Records(700);
  InsertFloorOptions o;
  o.shards = 3;
  o.batch = 500;  // two rounds; the first writes its shards in parallel (>= 128 rows each)
  StatusOr<FloorTiming> f = MeasureInsertFloor(dir, recs, o);
  ASSERT_TRUE(f.ok()) << f.status().ToString();
  EXPECT_GT(f->wall_seconds, 0);
  EXPECT_GT(f->cpu_seconds, 0);
  int64_t total = 0;
  for (uint32_t sh = 0; sh < o.shards; ++sh) {
    auto c = OpenShard(dir, sh, o.shards);
    ASSERT_NE(c, nullptr);
    internal::Stmt s = c->Prepare("SELECT audit_key, length(audit) FROM items");
    while (s.Step() == internal::StepResult::kRow) {
      EXPECT_EQ(ShardOf(s.Text(0), o.shards), sh) << s.Text(0);
      EXPECT_GT(s.Int(1), 600) << "the packed audit holds the 600-byte raw answer";
      ++total;
    }
    StatusOr<int64_t> idx = c->QueryInt("SELECT count(*) FROM sqlite_master WHERE type = 'index'");
    ASSERT_TRUE(idx.ok());
    EXPECT_EQ(*idx, 0) << "the bare table has no index";
  }
  EXPECT_EQ(total, 700);
}

TEST(InsertFloorTest, BankIndexesAndARerunStartsAfresh) {
  const std::string dir = testing::MakeTempDir("sqlite_floor") + "/floor";
  InsertFloorOptions o;
  o.shards = 2;
  o.indexes = FloorIndexes::kBank;
  ASSERT_TRUE(MeasureInsertFloor(dir, Records(50), o).ok());
  ASSERT_TRUE(MeasureInsertFloor(dir, Records(30), o).ok());  // removes the first run's files
  int64_t total = 0;
  for (uint32_t sh = 0; sh < o.shards; ++sh) {
    auto c = OpenShard(dir, sh, o.shards);
    ASSERT_NE(c, nullptr);
    StatusOr<int64_t> n = c->QueryInt("SELECT count(*) FROM items");
    ASSERT_TRUE(n.ok());
    total += *n;
    StatusOr<int64_t> idx = c->QueryInt("SELECT count(*) FROM sqlite_master WHERE type = 'index'");
    ASSERT_TRUE(idx.ok());
    EXPECT_EQ(*idx, 6);  // the bank's: key, lease order, instance, scene, sample, chosen audit
  }
  EXPECT_EQ(total, 30);
}

TEST(LookupFloorTest, ReadsEveryKeyOfARealBankAndNamesAMissingOne) {
  const std::string dir = testing::MakeTempDir("sqlite_floor") + "/bank";
  const std::vector<AuditRecord> recs = Records(200);
  {
    BankOptions o;
    o.create_shards = 3;
    auto bank = Bank::Open(dir, o);
    ASSERT_TRUE(bank.ok()) << bank.status().ToString();
    ASSERT_TRUE((*bank)->CommitAudits(recs).ok());
  }
  std::vector<std::string> keys;
  for (int i = 0; i < 500; ++i) keys.push_back(recs[(i * 37) % recs.size()].key());
  StatusOr<FloorTiming> f = MeasureLookupFloor(dir, 3, keys);
  ASSERT_TRUE(f.ok()) << f.status().ToString();
  EXPECT_GT(f->wall_seconds, 0);
  keys.push_back("never-stored");
  f = MeasureLookupFloor(dir, 3, keys);
  ASSERT_FALSE(f.ok());
  EXPECT_EQ(f.status().code(), StatusCode::kNotFound);
  EXPECT_NE(f.status().message().find("never-stored"), std::string::npos);
  // Another shard count than the bank's: the files are not there.
  EXPECT_FALSE(MeasureLookupFloor(dir, 2, {recs[0].key()}).ok());
}

TEST(InsertFloorTest, BadOptionsAreInvalidArgument) {
  const std::string dir = testing::MakeTempDir("sqlite_floor") + "/floor";
  InsertFloorOptions o;
  o.shards = 0;
  StatusOr<FloorTiming> f = MeasureInsertFloor(dir, Records(1), o);
  ASSERT_FALSE(f.ok());
  EXPECT_EQ(f.status().code(), StatusCode::kInvalidArgument);
  EXPECT_NE(f.status().message().find("shards"), std::string::npos);
  o.shards = 1;
  o.batch = 0;
  f = MeasureInsertFloor(dir, Records(1), o);
  ASSERT_FALSE(f.ok());
  EXPECT_NE(f.status().message().find("batch"), std::string::npos);
}

}  // namespace
}  // namespace visa::storage

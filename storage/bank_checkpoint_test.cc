// Background checkpoints, on real shard files: the reaper copies the WAL into the shard file
// while the bank is open, off the writers' path. A shard that has gone quiet has its audits in
// its file (a copy of the file alone holds them) within a second; a shard written one small
// transaction at a time keeps a WAL of a few MiB, not the 32 MiB the writer would let grow
// before checkpointing inline.
#include <gtest/gtest.h>
#include <sqlite3.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <thread>

#include "storage/bank.h"
#include "storage/sample_records.h"
#include "storage/shard_files.h"
#include "tests/tooling/subprocess.h"

namespace visa::storage {
namespace {

namespace fs = std::filesystem;
using visa::testing::MakeTempDir;

constexpr uint32_t kShards = 2;

std::string Shard(const std::string& dir, uint32_t i) {
  return (fs::path(dir) / internal::ShardFileName(i, kShards)).string();
}

// The file of a one-shard bank.
std::string Shard1(const std::string& dir) {
  return (fs::path(dir) / internal::ShardFileName(0, 1)).string();
}

// The checkpoint sequence number in a WAL file's header (bytes 12..15, big-endian): it moves
// each time a writer starts the log again from its beginning.
uint32_t WalCheckpointSequence(const std::string& wal) {
  std::ifstream in(wal, std::ios::binary);
  unsigned char h[16] = {};
  in.read(reinterpret_cast<char*>(h), sizeof h);
  return uint32_t{h[12]} << 24 | uint32_t{h[13]} << 16 | uint32_t{h[14]} << 8 | h[15];
}

// Rows of `items` in a copy of the shard file alone (no WAL beside it): what is checkpointed.
int64_t RowsInFileAlone(const std::string& shard) {
  const std::string copy = MakeTempDir("checkpoint_copy") + "/shard.sqlite";
  fs::copy_file(shard, copy);
  sqlite3* db = nullptr;
  int64_t n = -1;
  if (sqlite3_open_v2(copy.c_str(), &db, SQLITE_OPEN_READONLY, nullptr) == SQLITE_OK) {
    sqlite3_stmt* s = nullptr;
    if (sqlite3_prepare_v2(db, "SELECT count(*) FROM items", -1, &s, nullptr) == SQLITE_OK &&
        sqlite3_step(s) == SQLITE_ROW) {
      n = sqlite3_column_int64(s, 0);
    }
    sqlite3_finalize(s);
  }
  sqlite3_close(db);
  fs::remove_all(fs::path(copy).parent_path());
  return n;
}

TEST(BankCheckpointTest, AQuietShardIsCheckpointedIntoItsFileWhileTheBankIsOpen) {
  const std::string dir = MakeTempDir("bank_checkpoint_idle");
  BankOptions o;
  o.create_shards = kShards;
  auto bank = Bank::Open(dir, o);
  ASSERT_TRUE(bank.ok()) << bank.status().ToString();
  std::vector<AuditRecord> audits;
  for (int i = 0; i < 40; ++i) audits.push_back(SampleAudit(5, i));
  ASSERT_TRUE((*bank)->CommitAudits(audits).ok());
  // The WAL holds them at first; the reaper checkpoints a shard quiet for half a second.
  int64_t rows = 0;
  for (int tries = 0; tries < 100 && rows != 40; ++tries) {
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
    rows = RowsInFileAlone(Shard(dir, 0)) + RowsInFileAlone(Shard(dir, 1));
  }
  EXPECT_EQ(rows, 40) << "the shard files alone, with the bank still open";
}

TEST(BankCheckpointTest, SmallCommitsKeepTheWalSmall) {
  const std::string dir = MakeTempDir("bank_checkpoint_busy");
  BankOptions o;
  o.create_shards = 1;
  auto bank = Bank::Open(dir, o);
  ASSERT_TRUE(bank.ok()) << bank.status().ToString();
  const std::string wal = Shard1(dir) + "-wal";
  uintmax_t largest = 0;
  // Each commit rewrites a handful of pages: 3,000 of them are some 20,000 WAL frames. After
  // every 150 (some 1,000 frames, 4 MiB) the test waits for the reaper to have checkpointed
  // them and for the log to be reused from its start, however slowly a loaded machine
  // schedules the reaper (a reader preempted inside its read transaction delays a reuse by a
  // commit or two), so the figure depends on what the bank does, not on the machine's speed.
  int committed = 0;
  auto commit = [&] { return (*bank)->CommitAudits({SampleAudit(6, committed++)}).ok(); };
  while (committed < 3000) {
    ASSERT_TRUE(commit());
    if (committed % 150 != 0) continue;
    largest = std::max(largest, fs::file_size(wal));
    int64_t rows = 0;
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(60);
    while ((rows = RowsInFileAlone(Shard1(dir))) != committed &&
           std::chrono::steady_clock::now() < deadline) {
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    ASSERT_EQ(rows, committed) << "rows in the shard file alone: the reaper never checkpointed";
    const uint32_t before = WalCheckpointSequence(wal);
    while (WalCheckpointSequence(wal) == before && std::chrono::steady_clock::now() < deadline) {
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
      ASSERT_TRUE(commit());
    }
    ASSERT_NE(WalCheckpointSequence(wal), before) << "the log was never reused from its start";
  }
  largest = std::max(largest, fs::file_size(wal));
  // The writer alone would let it grow to 8,192 frames (32 MiB) before checkpointing.
  EXPECT_LT(largest, uintmax_t{16} << 20) << "largest WAL seen, bytes";
}

}  // namespace
}  // namespace visa::storage

// Opening a bank whose shard files were damaged from outside: emptied, removed, swapped with
// another bank's, overwritten, or with a corrupt page. Every such shard is refused, by writable
// and read-only opens alike, with the file and the way out named, and nothing is written to it;
// `salvage` saves the rest. Also: explicit creation, bank ids (and banks made before them), a
// creation interrupted between its links, and a disk that fills up (the power-cut VFS).
#include <gtest/gtest.h>
#include <sqlite3.h>

#include <filesystem>
#include <fstream>
#include <set>
#include <string>
#include <vector>

#include "core/shard.h"
#include "storage/bank.h"
#include "storage/bank_merge.h"
#include "storage/power_cut_vfs.h"
#include "storage/sample_records.h"
#include "storage/shard_files.h"
#include "storage/test_bank.h"
#include "tests/tooling/subprocess.h"

namespace visa::storage {
namespace {

namespace fs = std::filesystem;
using visa::testing::MakeTempDir;

constexpr uint32_t kShards = 4;
constexpr int kAudits = 400;

std::vector<AuditRecord> Audits(uint64_t seed, int n) {
  std::vector<AuditRecord> v;
  for (int i = 0; i < n; ++i) v.push_back(SampleAudit(seed, i));
  return v;
}

// A closed bank of kShards shards holding kAudits audits.
std::string MakeBank(uint64_t seed = 1, const std::string& dir = MakeTempDir("bank_open")) {
  return MakeSampleBank(dir, kShards, seed, kAudits);
}

std::string Shard(const std::string& dir, uint32_t i, uint32_t n = kShards) {
  return (fs::path(dir) / internal::ShardFileName(i, n)).string();
}

std::string Manifest(const std::string& dir) { return dir + "/bank-manifest.json"; }

// Every kind of open, writable (with and without a create count) and read-only.
std::vector<BankOptions> EveryOpen() {
  BankOptions writable, create, read_only, checked;
  create.create_shards = kShards;
  read_only.read_only = true;
  checked.quick_check = true;
  return {writable, create, read_only, checked};
}

void ExpectEveryOpenRefuses(const std::string& dir, const std::string& file,
                            const std::string& what) {
  for (const BankOptions& o : EveryOpen()) {
    auto bank = Bank::Open(dir, o);
    ASSERT_FALSE(bank.ok()) << "read_only=" << o.read_only << " create=" << o.create_shards;
    const std::string& m = bank.status().message();
    EXPECT_NE(m.find(file), std::string::npos) << m;
    EXPECT_NE(m.find(what), std::string::npos) << m;
    EXPECT_NE(m.find("restore that file from a backup"), std::string::npos) << m;
    EXPECT_NE(m.find("visa merge --salvage --out NEW_DIR --bank-shards 4 " + dir),
              std::string::npos)
        << m;
  }
}

int64_t SqliteInt(const std::string& path, const char* sql) {
  sqlite3* db = nullptr;
  EXPECT_EQ(sqlite3_open_v2(path.c_str(), &db, SQLITE_OPEN_READONLY, nullptr), SQLITE_OK);
  sqlite3_stmt* s = nullptr;
  int64_t v = -1;
  if (sqlite3_prepare_v2(db, sql, -1, &s, nullptr) == SQLITE_OK && sqlite3_step(s) == SQLITE_ROW) {
    v = sqlite3_column_int64(s, 0);
  }
  sqlite3_finalize(s);
  sqlite3_close(db);
  return v;
}

std::string SqliteText(const std::string& path, const char* sql) {
  sqlite3* db = nullptr;
  EXPECT_EQ(sqlite3_open_v2(path.c_str(), &db, SQLITE_OPEN_READONLY, nullptr), SQLITE_OK);
  sqlite3_stmt* s = nullptr;
  std::string v;
  if (sqlite3_prepare_v2(db, sql, -1, &s, nullptr) == SQLITE_OK && sqlite3_step(s) == SQLITE_ROW &&
      sqlite3_column_text(s, 0) != nullptr) {
    v = reinterpret_cast<const char*>(sqlite3_column_text(s, 0));
  }
  sqlite3_finalize(s);
  sqlite3_close(db);
  return v;
}

void SqliteExec(const std::string& path, const char* sql) {
  sqlite3* db = nullptr;
  ASSERT_EQ(sqlite3_open(path.c_str(), &db), SQLITE_OK);
  EXPECT_EQ(sqlite3_exec(db, sql, nullptr, nullptr, nullptr), SQLITE_OK) << sqlite3_errmsg(db);
  sqlite3_close(db);
}

TEST(BankOpenTest, AZeroByteShardIsRefusedAndNeverRecreated) {
  const std::string dir = MakeBank();
  fs::resize_file(Shard(dir, 0), 0);
  ExpectEveryOpenRefuses(dir, Shard(dir, 0), "is empty (0 bytes)");
  EXPECT_EQ(fs::file_size(Shard(dir, 0)), 0u) << "no open wrote to it";
  EXPECT_FALSE(fs::exists(Shard(dir, 0) + "-wal"));
}

TEST(BankOpenTest, AShardWithNoBankDataIsRefused) {
  const std::string dir = MakeBank();
  fs::remove(Shard(dir, 1));
  // A valid SQLite file with no tables (pages written, nothing in them).
  SqliteExec(Shard(dir, 1), "CREATE TABLE t(x); DROP TABLE t");
  ExpectEveryOpenRefuses(dir, Shard(dir, 1), "holds no bank data");
}

TEST(BankOpenTest, AMissingShardIsRefusedWithTheWayOut) {
  const std::string dir = MakeBank();
  fs::remove(Shard(dir, 2));
  for (const BankOptions& o : EveryOpen()) {
    auto bank = Bank::Open(dir, o);
    ASSERT_FALSE(bank.ok());
    EXPECT_NE(bank.status().message().find(internal::ShardFileName(2, kShards) + " is missing"),
              std::string::npos)
        << bank.status().message();
    EXPECT_NE(bank.status().message().find("visa merge --salvage"), std::string::npos);
  }
  EXPECT_FALSE(fs::exists(Shard(dir, 2)));
}

TEST(BankOpenTest, AnotherBanksShardIsRefused) {
  const std::string dir = MakeBank(1);
  const std::string other = MakeBank(2);
  fs::copy_file(Shard(other, 3), Shard(dir, 3), fs::copy_options::overwrite_existing);
  ExpectEveryOpenRefuses(dir, Shard(dir, 3), "belongs to another bank");
  // The bank's own id is in the other shards' files, unchanged.
  EXPECT_EQ(SqliteText(Shard(dir, 0), "SELECT value FROM meta WHERE name = 'bank_id'").size(), 32u);
}

// A bank's identity is its manifest's, not a vote of its shards: with one foreign shard of two,
// a vote tied and blamed the genuine shard, and a salvage kept the foreign audits.
TEST(BankOpenTest, AsManyForeignShardsAsGenuineOnesStillBlameTheForeignOne) {
  const std::string dir = MakeTempDir("bank_open_half"), other = MakeTempDir("bank_open_other");
  for (const auto& [d, seed] : {std::pair{dir, 1}, std::pair{other, 2}}) {
    BankOptions o;
    o.create_shards = 2;
    auto bank = Bank::Open(d, o);
    ASSERT_TRUE(bank.ok()) << bank.status().ToString();
    ASSERT_TRUE((*bank)->CommitAudits(Audits(seed, 100)).ok());
  }
  const std::string foreign = Shard(dir, 0, 2), genuine = Shard(dir, 1, 2);
  fs::copy_file(Shard(other, 0, 2), foreign, fs::copy_options::overwrite_existing);
  BankOptions create, read_only, checked;
  create.create_shards = 2;
  read_only.read_only = true;
  checked.quick_check = true;
  for (const BankOptions& o : {BankOptions{}, create, read_only, checked}) {
    auto bank = Bank::Open(dir, o);
    ASSERT_FALSE(bank.ok()) << "read_only=" << o.read_only;
    const std::string& m = bank.status().message();
    EXPECT_NE(m.find(foreign + " belongs to another bank"), std::string::npos) << m;
    EXPECT_NE(m.find(Manifest(dir)), std::string::npos) << m;
    EXPECT_EQ(m.find(genuine), std::string::npos) << m;
  }
  read_only.salvage = true;
  auto bank = Bank::Open(dir, read_only);
  ASSERT_TRUE(bank.ok()) << bank.status().ToString();
  ASSERT_EQ((*bank)->unusable_shards().size(), 1u);
  EXPECT_NE((*bank)->unusable_shards()[0].find(foreign), std::string::npos);
  int in_genuine = 0;
  for (const AuditRecord& r : Audits(1, 100)) in_genuine += ShardOf(r.key(), 2) == 1;
  ASSERT_GT(in_genuine, 0);
  bank->reset();

  std::unique_ptr<Bank> merged = OpenTestBank(MakeTempDir("bank_open_half_saved"), 2);
  ASSERT_NE(merged, nullptr);
  MergeOptions mo;
  mo.salvage = true;
  auto r = MergeBanks({dir}, *merged, mo);
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  ASSERT_EQ(r->sources[0].skipped_shards.size(), 1u);
  EXPECT_NE(r->sources[0].skipped_shards[0].find(foreign), std::string::npos);
  EXPECT_EQ(*merged->CountAudits(), in_genuine);
  for (const AuditRecord& a : Audits(1, 100)) {
    EXPECT_EQ(merged->GetAudit(a.key()).ok(), ShardOf(a.key(), 2) == 1) << a.key();
  }
}

// Banks made before manifests: read as before, given one by their first writable open when
// their shards agree; when they do not, nothing guesses which is the bank's.
TEST(BankOpenTest, ABankMadeBeforeManifestsGetsOneAndShardsThatDisagreeAreNotJudgedByVote) {
  auto age = [](const std::string& dir) {
    for (uint32_t i = 0; i < kShards; ++i) {
      SqliteExec(Shard(dir, i), "DELETE FROM meta WHERE name = 'shard_id'");
    }
    fs::remove(Manifest(dir));
  };
  const std::string dir = MakeBank(1);
  const std::string id = SqliteText(Shard(dir, 0), "SELECT value FROM meta WHERE name = 'bank_id'");
  age(dir);
  BankOptions ro;
  ro.read_only = true;
  {
    auto bank = Bank::Open(dir, ro);
    ASSERT_TRUE(bank.ok()) << bank.status().ToString();
    EXPECT_EQ((*bank)->bank_id(), id);
  }
  EXPECT_FALSE(fs::exists(Manifest(dir))) << "a read-only open writes nothing";
  ASSERT_TRUE(Bank::Open(dir, BankOptions{}).ok());
  ASSERT_TRUE(fs::exists(Manifest(dir)));
  const std::string manifest = visa::testing::ReadFile(Manifest(dir));
  EXPECT_NE(manifest.find("\"bank_id\": \"" + id + "\""), std::string::npos) << manifest;
  for (uint32_t i = 0; i < kShards; ++i) {
    const std::string shard_id =
        SqliteText(Shard(dir, i), "SELECT value FROM meta WHERE name = 'shard_id'");
    EXPECT_EQ(shard_id.size(), 32u);
    EXPECT_NE(manifest.find(shard_id), std::string::npos) << manifest;
  }

  // Two old banks mixed: three shards of one and one of the other. A vote would blame the one.
  const std::string mixed = MakeBank(3), other = MakeBank(4);
  age(mixed);
  age(other);
  fs::copy_file(Shard(other, 2), Shard(mixed, 2), fs::copy_options::overwrite_existing);
  BankOptions salvage = ro;
  salvage.salvage = true;
  for (const BankOptions& o : {BankOptions{}, ro, salvage}) {
    auto bank = Bank::Open(mixed, o);
    ASSERT_FALSE(bank.ok()) << "read_only=" << o.read_only << " salvage=" << o.salvage;
    const std::string& m = bank.status().message();
    EXPECT_NE(m.find("record different bank ids"), std::string::npos) << m;
    EXPECT_NE(m.find(Shard(mixed, 2) + ": bank id "), std::string::npos) << m;
    EXPECT_NE(m.find("no manifest"), std::string::npos) << m;
    EXPECT_NE(m.find("move the shard files that are not this bank's out of " + mixed),
              std::string::npos)
        << m;
  }
  EXPECT_FALSE(fs::exists(Manifest(mixed)));
  // The way out it names: the foreign file moved away, the salvage saves the rest.
  fs::rename(Shard(mixed, 2), mixed + "/foreign.sqlite");
  auto saved = Bank::Open(mixed, salvage);
  ASSERT_TRUE(saved.ok()) << saved.status().ToString();
  EXPECT_EQ((*saved)->unusable_shards().size(), 1u);
}

TEST(BankOpenTest, AFileThatIsNotADatabaseIsRefusedAsDataLoss) {
  const std::string dir = MakeBank();
  std::ofstream(Shard(dir, 1), std::ios::binary | std::ios::trunc) << std::string(8192, 'x');
  for (const BankOptions& o : EveryOpen()) {
    auto bank = Bank::Open(dir, o);
    ASSERT_FALSE(bank.ok());
    EXPECT_EQ(bank.status().code(), StatusCode::kDataLoss) << bank.status().ToString();
    EXPECT_NE(bank.status().message().find(Shard(dir, 1)), std::string::npos);
    EXPECT_NE(bank.status().message().find("visa merge --salvage"), std::string::npos);
  }
}

TEST(BankOpenTest, QuickCheckAtOpenRefusesACorruptPage) {
  const std::string dir = MakeBank();
  const std::string path = Shard(dir, 2);
  const int64_t page = SqliteInt(path, "PRAGMA page_size");
  const int64_t pages = SqliteInt(path, "PRAGMA page_count");
  ASSERT_GT(pages, 6);
  {
    // A page in the middle of the file (a b-tree page of the items) overwritten with garbage.
    std::fstream f(path, std::ios::binary | std::ios::in | std::ios::out);
    f.seekp(page * (pages / 2));
    f << std::string(static_cast<size_t>(page), '\x5a');
  }
  BankOptions unchecked;
  unchecked.read_only = true;
  EXPECT_TRUE(Bank::Open(dir, unchecked).ok()) << "the header is fine: only a full read tells";
  for (bool read_only : {false, true}) {
    BankOptions o;
    o.read_only = read_only;
    o.quick_check = true;
    auto bank = Bank::Open(dir, o);
    ASSERT_FALSE(bank.ok());
    EXPECT_EQ(bank.status().code(), StatusCode::kDataLoss);
    EXPECT_NE(bank.status().message().find(path + " fails quick_check"), std::string::npos)
        << bank.status().message();
  }
  auto bank = Bank::Open(dir, unchecked);
  ASSERT_TRUE(bank.ok());
  EXPECT_TRUE((*bank)->CheckShardIntegrity(0, false).ok());
  Status damaged = (*bank)->CheckShardIntegrity(2, false);
  EXPECT_EQ(damaged.code(), StatusCode::kDataLoss);
  EXPECT_NE(damaged.message().find(path), std::string::npos) << damaged.message();
}

TEST(BankOpenTest, SalvageSavesTheOtherShards) {
  const std::string dir = MakeBank();
  int64_t in_shard_1 = 0;
  {
    BankOptions o;
    o.read_only = true;
    auto bank = Bank::Open(dir, o);
    ASSERT_TRUE(bank.ok());
    for (const AuditRecord& r : Audits(1, kAudits)) {
      ASSERT_TRUE((*bank)->GetItem(r.key()).ok());
      in_shard_1 += ShardOf(r.key(), kShards) == 1;
    }
  }
  ASSERT_GT(in_shard_1, 0);
  fs::resize_file(Shard(dir, 1), 0);
  BankOptions o;
  o.read_only = true;
  o.salvage = true;
  auto bank = Bank::Open(dir, o);
  ASSERT_TRUE(bank.ok()) << bank.status().ToString();
  ASSERT_EQ((*bank)->unusable_shards().size(), 1u);
  EXPECT_NE((*bank)->unusable_shards()[0].find(Shard(dir, 1)), std::string::npos);
  auto n = (*bank)->CountAudits();
  ASSERT_TRUE(n.ok());
  EXPECT_EQ(*n, kAudits - in_shard_1);
  bank->reset();

  const std::string out = MakeTempDir("bank_open_saved");
  BankOptions oo;
  oo.create_shards = 2;
  auto merged = Bank::Open(out, oo);
  ASSERT_TRUE(merged.ok());
  MergeOptions mo;
  EXPECT_FALSE(MergeBanks({dir}, **merged, mo).ok()) << "without salvage the damage stops it";
  mo.salvage = true;
  auto r = MergeBanks({dir}, **merged, mo);
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  EXPECT_EQ(r->sources[0].skipped_shards.size(), 1u);
  EXPECT_EQ(*(*merged)->CountAudits(), kAudits - in_shard_1);
}

TEST(BankOpenTest, CreationIsExplicitAndWhole) {
  const std::string dir = MakeTempDir("bank_open_new") + "/bank";
  auto none = Bank::Open(dir, BankOptions{});
  EXPECT_EQ(none.status().code(), StatusCode::kNotFound);
  EXPECT_NE(none.status().message().find("--bank-shards"), std::string::npos);
  EXPECT_FALSE(fs::exists(dir)) << "a plain open creates nothing";
  BankOptions o;
  o.create_shards = kShards;
  auto bank = Bank::Open(dir, o);
  ASSERT_TRUE(bank.ok()) << bank.status().ToString();
  EXPECT_EQ((*bank)->bank_id().size(), 32u);
  bank->reset();
  std::vector<std::string> names;
  for (const auto& e : fs::directory_iterator(dir)) names.push_back(e.path().filename());
  EXPECT_EQ(names.size(), kShards + 1) << "the shards and the manifest; no staging directory or "
                                          "log left behind";
  const std::string manifest = visa::testing::ReadFile(Manifest(dir));
  const std::string id = SqliteText(Shard(dir, 0), "SELECT value FROM meta WHERE name = 'bank_id'");
  EXPECT_NE(manifest.find("\"bank_id\": \"" + id + "\""), std::string::npos) << manifest;
  EXPECT_NE(manifest.find("\"shard_count\": 4"), std::string::npos) << manifest;
  std::set<std::string> shard_ids;
  for (uint32_t i = 0; i < kShards; ++i) {
    EXPECT_EQ(SqliteText(Shard(dir, i), "SELECT value FROM meta WHERE name = 'bank_id'"), id);
    const std::string shard_id =
        SqliteText(Shard(dir, i), "SELECT value FROM meta WHERE name = 'shard_id'");
    EXPECT_NE(manifest.find("\"shard_id\": \"" + shard_id + "\""), std::string::npos) << manifest;
    shard_ids.insert(shard_id);
  }
  EXPECT_EQ(shard_ids.size(), kShards) << "each shard its own id";
  // A manifest with its shards gone: not a place to make a new bank silently.
  for (uint32_t i = 0; i < kShards; ++i) fs::remove(Shard(dir, i));
  auto gone = Bank::Open(dir, o);
  ASSERT_FALSE(gone.ok());
  EXPECT_NE(gone.status().message().find("the bank's shards are gone"), std::string::npos)
      << gone.status().message();
}

TEST(BankOpenTest, ACreationInterruptedBetweenItsLinksIsCompletedByTheNextWritableOpen) {
  const std::string dir = MakeTempDir("bank_open_torn");
  {
    BankOptions o;
    o.create_shards = kShards;
    ASSERT_TRUE(Bank::Open(dir, o).ok());
  }
  // As a creation that died after linking shards 0..2: shard 3 still in its staging directory.
  fs::create_directories(dir + "/.creating-0123");
  fs::rename(Shard(dir, 3), dir + "/.creating-0123/" + internal::ShardFileName(3, kShards));
  BankOptions ro;
  ro.read_only = true;
  EXPECT_FALSE(Bank::Open(dir, ro).ok()) << "a read-only open never completes it";
  auto bank = Bank::Open(dir, BankOptions{});
  ASSERT_TRUE(bank.ok()) << bank.status().ToString();
  EXPECT_TRUE(fs::exists(Shard(dir, 3)));
  EXPECT_FALSE(fs::exists(dir + "/.creating-0123"));
}

TEST(BankOpenTest, ABankMadeBeforeBankIdsGetsOneAtItsFirstWritableOpen) {
  const std::string dir = MakeBank();
  for (uint32_t i = 0; i < kShards; ++i) {
    SqliteExec(Shard(dir, i), "DELETE FROM meta WHERE name IN ('bank_id', 'shard_id')");
  }
  fs::remove(Manifest(dir));  // nor a manifest
  BankOptions ro;
  ro.read_only = true;
  {
    auto bank = Bank::Open(dir, ro);
    ASSERT_TRUE(bank.ok()) << bank.status().ToString();
    EXPECT_EQ((*bank)->bank_id(), "");
    EXPECT_EQ(*(*bank)->CountAudits(), kAudits);
  }
  std::string id;
  {
    auto bank = Bank::Open(dir, BankOptions{});
    ASSERT_TRUE(bank.ok()) << bank.status().ToString();
    id = (*bank)->bank_id();
    EXPECT_EQ(id.size(), 32u);
  }
  for (uint32_t i = 0; i < kShards; ++i) {
    EXPECT_EQ(SqliteText(Shard(dir, i), "SELECT value FROM meta WHERE name = 'bank_id'"), id);
  }
  auto again = Bank::Open(dir, ro);
  ASSERT_TRUE(again.ok());
  EXPECT_EQ((*again)->bank_id(), id);
  // From now on another bank's shard is told apart.
  const std::string other = MakeBank(2);
  fs::copy_file(Shard(other, 0), Shard(dir, 0), fs::copy_options::overwrite_existing);
  again->reset();
  EXPECT_FALSE(Bank::Open(dir, ro).ok());
}

TEST(BankOpenTest, AFullDiskRefusesWritesAndChangesNothingUntilSpaceReturns) {
  const std::string dir = MakeBank();
  PowerCutVfs vfs;
  auto bank = Bank::Open(dir, BankOptions{});
  ASSERT_TRUE(bank.ok());
  std::vector<AuditRecord> more;
  for (int i = kAudits; i < kAudits + 50; ++i) more.push_back(SampleAudit(1, i));
  vfs.SetDiskFull(true);
  Status s = (*bank)->CommitAudits(more);
  EXPECT_EQ(s.code(), StatusCode::kResourceExhausted) << s.ToString();
  EXPECT_GT(vfs.refused_writes(), 0);
  EXPECT_EQ(*(*bank)->CountAudits(), kAudits) << "the refused transaction left nothing";
  EXPECT_TRUE((*bank)->GetAudit(SampleAudit(1, 3).key()).ok()) << "reads go on";
  vfs.SetDiskFull(false);
  EXPECT_TRUE((*bank)->CommitAudits(more).ok());
  EXPECT_EQ(*(*bank)->CountAudits(), kAudits + 50);
}

TEST(BankOpenTest, ExpireLeasesKeepsWhatTheWorkerStillHolds) {
  const std::string dir = MakeTempDir("bank_open_expire");
  int64_t now = 1'000'000;
  BankOptions o;
  o.create_shards = 2;
  o.now_ms = [&now] { return now; };
  auto bank = Bank::Open(dir, o);
  ASSERT_TRUE(bank.ok());
  std::vector<CropToEnqueue> crops;
  for (int i = 0; i < 4; ++i) crops.push_back({SampleCrop(3, i), SampleJpeg(3, i)});
  ASSERT_TRUE((*bank)->Enqueue(crops, false).ok());
  auto leased = (*bank)->LeasePending(4, std::chrono::seconds(1));
  ASSERT_TRUE(leased.ok());
  ASSERT_EQ(leased->size(), 4u);
  now += 2000;
  const std::string kept = (*leased)[0].crop.audit_key;
  auto n = (*bank)->ExpireLeases([&kept](std::string_view k) { return k == kept; });
  ASSERT_TRUE(n.ok());
  EXPECT_EQ(*n, 3);
  EXPECT_EQ((*bank)->GetItem(kept)->state, CropState::kLeased);
  // A release that refunds the lease: the attempt does not count.
  const std::string other = (*leased)[1].crop.audit_key;
  auto again = (*bank)->LeasePending(4, std::chrono::seconds(1));
  ASSERT_TRUE(again.ok());
  EXPECT_EQ((*bank)->GetItem(other)->attempts, 2);
  ASSERT_TRUE((*bank)->ReleaseLease(other, "disk full", /*refund_attempt=*/true).ok());
  EXPECT_EQ((*bank)->GetItem(other)->attempts, 1);
  EXPECT_EQ((*bank)->GetItem(other)->state, CropState::kPending);
}

// Closing a bank checkpoints every shard into its file: nothing the bank wrote is left in a
// -wal file beside it, so a shard file copied on its own holds all its rows. (The shards close
// in parallel; the writer, the only connection that can checkpoint, must close last.)
TEST(BankOpenTest, ClosingCheckpointsEveryShardIntoItsFile) {
  const std::string dir = MakeTempDir("bank_close");
  {
    BankOptions o;
    o.create_shards = kShards;
    auto bank = Bank::Open(dir, o);
    ASSERT_TRUE(bank.ok()) << bank.status().ToString();
    const std::vector<AuditRecord> audits = Audits(3, kAudits);
    ASSERT_TRUE((*bank)->CommitAudits(audits).ok());
    // Readers and watchers open too: a reader closed after the writer could not checkpoint.
    for (int i = 0; i < kAudits; i += 37) ASSERT_TRUE((*bank)->GetAudit(audits[i].key()).ok());
  }
  int64_t rows = 0;
  for (uint32_t i = 0; i < kShards; ++i) {
    EXPECT_FALSE(fs::exists(Shard(dir, i) + "-wal")) << Shard(dir, i);
    EXPECT_FALSE(fs::exists(Shard(dir, i) + "-shm")) << Shard(dir, i);
    const std::string alone = MakeTempDir("bank_close_copy") + "/shard.sqlite";
    fs::copy_file(Shard(dir, i), alone);
    rows += SqliteInt(alone, "SELECT count(*) FROM items");
  }
  EXPECT_EQ(rows, kAudits);
}

}  // namespace
}  // namespace visa::storage

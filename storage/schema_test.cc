// Forward migrations from the first schema version, and version checks on open.
#include "storage/schema.h"

#include <gtest/gtest.h>

#include <filesystem>

#include "storage/bank.h"
#include "storage/row_codec.h"
#include "storage/sample_records.h"
#include "storage/shard_files.h"
#include "tests/tooling/subprocess.h"

namespace visa::storage::internal {
namespace {

// Writes a one-shard bank exactly as a version-1 program left it: schema v1, its meta rows and
// a few audits and crops. The rows are encoded by today's codec into a scratch shard of the
// current schema, then the columns version 1 has are copied over (table_info of the v1 file),
// so the test keeps working as later versions add columns.
void WriteV1Bank(const std::string& dir, const std::vector<AuditRecord>& audits,
                 const CropRecord& pending) {
  std::filesystem::create_directories(dir);
  const std::string scratch = dir + "/../v1-scratch.sqlite";
  {
    auto c = Connection::Open(scratch, OpenMode::kCreate, 1000);
    ASSERT_TRUE(c.ok()) << c.status().ToString();
    Connection& w = **c;
    ASSERT_TRUE(MigrateTo(w).ok());
    const std::string sql = "INSERT INTO items(audit_key, state, attempts, created_ms, " +
                            CropColumns() + ", " + AuditColumns() + ") VALUES(?1, 2, ?2, ?3, " +
                            Placeholders(4, kCropParams) + ", " +
                            Placeholders(4 + kCropParams, kAuditParams) + ")";
    std::string crop_blob, audit_blob;
    for (const AuditRecord& r : audits) {
      Stmt s = w.Prepare(sql);
      s.BindText(1, r.key());
      s.BindInt(2, r.attempts);
      s.BindInt(3, r.created_unix_ms);
      BindCrop(s, 4, r.crop, &crop_blob);
      BindAudit(s, 4 + kCropParams, r, &audit_blob);
      ASSERT_TRUE(s.Run("insert row").ok());
    }
    Stmt q =
        w.Prepare("INSERT INTO items(audit_key, state, attempts, created_ms, " + CropColumns() +
                  ") VALUES(?1, 1, 1, 5, " + Placeholders(2, kCropParams) + ")");
    q.BindText(1, pending.audit_key);
    BindCrop(q, 2, pending, &crop_blob);
    ASSERT_TRUE(q.Run("insert leased crop").ok());
  }
  auto c = Connection::Open(dir + "/" + ShardFileName(0, 1), OpenMode::kCreate, 1000);
  ASSERT_TRUE(c.ok()) << c.status().ToString();
  Connection& w = **c;
  ASSERT_TRUE(MigrateTo(w, 1).ok());
  ASSERT_EQ(*SchemaVersionOf(w), 1);
  ASSERT_TRUE(w.Exec("INSERT INTO meta VALUES('format', 'visa-audit-bank'), ('shard_index', 0), "
                     "('shard_count', 1), ('created_ms', 1)")
                  .ok());
  std::string columns;
  {
    Stmt t = w.Prepare("SELECT name FROM pragma_table_info('items') ORDER BY cid");
    while (t.Step() == StepResult::kRow) columns += (columns.empty() ? "" : ", ") + t.Text(0);
  }
  ASSERT_EQ(columns.find("view_rank"), std::string::npos) << "not a v1 table: " << columns;
  Stmt attach = w.Prepare("ATTACH DATABASE ?1 AS cur");
  attach.BindText(1, scratch);
  ASSERT_TRUE(attach.Run("attach").ok());
  ASSERT_TRUE(
      w.Exec(("INSERT INTO items(" + columns + ") SELECT " + columns + " FROM cur.items").c_str())
          .ok());
  ASSERT_TRUE(w.Exec("DETACH DATABASE cur").ok());
}

TEST(SchemaTest, AVersionOneBankMigratesAndKeepsEverything) {
  std::string dir = visa::testing::MakeTempDir("schema_v1") + "/bank";
  std::vector<AuditRecord> audits;
  for (int i = 0; i < 20; ++i) audits.push_back(SampleAudit(4, i));
  CropRecord leased = SampleCrop(4, 100);
  WriteV1Bank(dir, audits, leased);

  // Read-only cannot migrate: it says what to do.
  BankOptions ro;
  ro.read_only = true;
  auto r = Bank::Open(dir, ro);
  EXPECT_EQ(r.status().code(), StatusCode::kFailedPrecondition);
  EXPECT_NE(r.status().message().find("open it writable once to migrate"), std::string::npos);

  auto bank = Bank::Open(dir, BankOptions{});
  ASSERT_TRUE(bank.ok()) << bank.status().ToString();
  for (const AuditRecord& a : audits) EXPECT_EQ(*(*bank)->GetAudit(a.key()), a);
  // v2 features work on the migrated shard.
  RunInfo run;
  run.model = "m";
  ASSERT_TRUE((*bank)->BeginRun(run).ok());
  EXPECT_EQ((*bank)->Runs()->size(), 1u);
  // The v1 lease (long expired) went back to pending on open.
  EXPECT_EQ((*bank)->GetItem(leased.audit_key)->state, storage::CropState::kPending);
  EXPECT_TRUE((*bank)->CheckIntegrity().ok());
  bank->reset();

  auto c = Connection::Open(dir + "/" + ShardFileName(0, 1), OpenMode::kReadOnly, 1000);
  EXPECT_EQ(*SchemaVersionOf(**c), kSchemaVersion);
  // And a read-only open now succeeds.
  EXPECT_TRUE(Bank::Open(dir, ro).ok());
}

TEST(SchemaTest, EveryMigrationStepKeepsTheFileIntact) {
  std::string dir = visa::testing::MakeTempDir("schema_steps");
  auto c = Connection::Open(dir + "/s.sqlite", OpenMode::kCreate, 1000);
  ASSERT_TRUE(c.ok());
  for (int v = 1; v <= kSchemaVersion; ++v) {
    ASSERT_TRUE(MigrateTo(**c, v).ok()) << v;
    EXPECT_EQ(*SchemaVersionOf(**c), v);
    EXPECT_EQ(*(*c)->QueryInt("SELECT count(*) FROM pragma_integrity_check WHERE "
                              "integrity_check != 'ok'"),
              0);
  }
  EXPECT_TRUE(MigrateTo(**c).ok());  // already current: nothing to do
}

TEST(SchemaTest, ANewerShardIsRefused) {
  std::string dir = visa::testing::MakeTempDir("schema_newer");
  {
    BankOptions o;
    o.create_shards = 1;
    ASSERT_TRUE(Bank::Open(dir, o).ok());
  }
  {
    auto c = Connection::Open(dir + "/" + ShardFileName(0, 1), OpenMode::kReadWrite, 1000);
    ASSERT_TRUE((*c)->Exec("PRAGMA user_version = 99").ok());
  }
  auto b = Bank::Open(dir, BankOptions{});
  EXPECT_EQ(b.status().code(), StatusCode::kFailedPrecondition);
  EXPECT_NE(b.status().message().find("schema version 99"), std::string::npos);
  EXPECT_NE(b.status().message().find("upgrade visa"), std::string::npos);
}

TEST(SchemaTest, AForeignSqliteFileIsNotTouched) {
  std::string dir = visa::testing::MakeTempDir("schema_foreign");
  {
    auto c = Connection::Open(dir + "/" + ShardFileName(0, 1), OpenMode::kCreate, 1000);
    ASSERT_TRUE((*c)->Exec("CREATE TABLE notes(x)").ok());
  }
  auto b = Bank::Open(dir, BankOptions{});
  EXPECT_EQ(b.status().code(), StatusCode::kFailedPrecondition);
  EXPECT_NE(b.status().message().find("not an audit bank shard"), std::string::npos);
}

}  // namespace
}  // namespace visa::storage::internal

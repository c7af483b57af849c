// Forward migrations from the first schema version, and version checks on open.
#include "storage/schema.h"

#include <gtest/gtest.h>

#include <chrono>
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

// Writes a one-shard bank as a version-2 program (today's main before views) left it: schema v2,
// its meta rows, audited rows and a pending crop written with the v2 column list. The packed
// blobs (unchanged by v3) are made by the codec in a scratch v3 file.
void WriteV2Bank(const std::string& dir, const std::vector<AuditRecord>& audits,
                 const CropRecord& pending) {
  std::filesystem::create_directories(dir);
  auto scratch = Connection::Open(dir + "/../scratch.sqlite", OpenMode::kCreate, 1000);
  ASSERT_TRUE(scratch.ok());
  ASSERT_TRUE(MigrateTo(**scratch).ok());
  auto c = Connection::Open(dir + "/" + ShardFileName(0, 1), OpenMode::kCreate, 1000);
  ASSERT_TRUE(c.ok()) << c.status().ToString();
  Connection& w = **c;
  ASSERT_TRUE(MigrateTo(w, 2).ok());
  ASSERT_TRUE(w.Exec("INSERT INTO meta VALUES('format', 'visa-audit-bank'), ('shard_index', 0), "
                     "('shard_count', 1), ('created_ms', 1)")
                  .ok());
  // The blobs of a record, as the codec packs them.
  auto blobs = [&](const AuditRecord& r, bool with_audit) {
    std::string crop_blob, audit_blob;
    Stmt ins = (*scratch)->Prepare("INSERT INTO items(audit_key, state, created_ms, " +
                                   CropColumns() + ", " + AuditColumns() + ") VALUES(?1, 2, 0, " +
                                   Placeholders(2, kCropParams) + ", " +
                                   Placeholders(2 + kCropParams, kAuditParams) + ")");
    ins.BindText(1, r.key());
    BindCrop(ins, 2, r.crop, &crop_blob);
    BindAudit(ins, 2 + kCropParams, r, &audit_blob);
    EXPECT_TRUE(ins.Run("scratch").ok());
    Stmt q = (*scratch)->Prepare("SELECT crop, audit FROM items WHERE audit_key = ?1");
    q.BindText(1, r.key());
    EXPECT_EQ(q.Step(), StepResult::kRow);
    return std::pair<std::string, std::string>(q.Blob(0), with_audit ? q.Blob(1) : "");
  };
  // The v2 program's INSERT, column for column.
  const char* kV2Sql =
      "INSERT INTO items(audit_key, state, attempts, created_ms, scene_token, sample_token, "
      "annotation_class, image_hash, crop, status, cls, confidence, confusion_mask, visibility, "
      "reliability, completed_ms, audit) VALUES(?1, 2, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10, ?11, "
      "?12, ?13, ?14, ?15, ?16)";
  for (const AuditRecord& r : audits) {
    auto [crop, audit] = blobs(r, true);
    Stmt s = w.Prepare(kV2Sql);
    s.BindText(1, r.key());
    s.BindInt(2, r.attempts);
    s.BindInt(3, r.created_unix_ms);
    s.BindText(4, r.crop.scene_token);
    s.BindText(5, r.crop.sample_token);
    if (r.crop.annotation_class)
      s.BindInt(6, Index(*r.crop.annotation_class));
    else
      s.BindNull(6);
    s.BindText(7, r.crop.image_hash);
    s.BindBlobRef(8, crop);
    s.BindInt(9, static_cast<int>(r.status));
    if (r.audit.cls)
      s.BindInt(10, Index(*r.audit.cls));
    else
      s.BindNull(10);
    s.BindOptDouble(11, r.audit.confidence);
    int64_t mask = 0;
    if (r.audit.confusions) {
      for (const Confusion& k : *r.audit.confusions) mask |= int64_t{1} << Index(k.cls);
      s.BindInt(12, mask);
    } else {
      s.BindNull(12);
    }
    if (r.audit.visibility)
      s.BindInt(13, static_cast<int>(*r.audit.visibility));
    else
      s.BindNull(13);
    s.BindOptDouble(14, r.audit.reliability);
    s.BindInt(15, r.completed_unix_ms);
    s.BindBlobRef(16, audit);
    ASSERT_TRUE(s.Run("insert v2 row").ok());
  }
  AuditRecord p;
  p.crop = pending;
  auto [crop, unused] = blobs(p, false);
  Stmt q = w.Prepare(
      "INSERT INTO items(audit_key, state, attempts, created_ms, scene_token, sample_token, "
      "annotation_class, image_hash, crop) VALUES(?1, 0, 0, 5, ?2, ?3, NULL, ?4, ?5)");
  q.BindText(1, pending.audit_key);
  q.BindText(2, pending.scene_token);
  q.BindText(3, pending.sample_token);
  q.BindText(4, pending.image_hash);
  q.BindBlobRef(5, crop);
  ASSERT_TRUE(q.Run("insert v2 pending crop").ok());
}

TEST(SchemaTest, AVersionTwoBankMigratesToViewsAndReadsAsBefore) {
  std::string dir = visa::testing::MakeTempDir("schema_v2") + "/bank";
  std::vector<AuditRecord> audits;
  for (int i = 0; i < 20; ++i) audits.push_back(SampleAudit(5, i));
  CropRecord pending = SampleCrop(5, 100);
  pending.annotation_class.reset();
  WriteV2Bank(dir, audits, pending);

  auto bank = Bank::Open(dir, BankOptions{});
  ASSERT_TRUE(bank.ok()) << bank.status().ToString();
  Bank& b = **bank;
  // Every audit is its instance's chosen one: point, batch, list, scan and stats read it.
  for (const AuditRecord& a : audits) EXPECT_EQ(*b.GetAudit(a.key()), a);
  std::vector<std::string> keys;
  for (const AuditRecord& a : audits) keys.push_back(a.key());
  EXPECT_EQ(b.BatchGet(keys)->found.size(), audits.size());
  EXPECT_EQ(b.List({}, "", 100)->records.size(), audits.size());
  EXPECT_EQ(b.AuditsOfSample(audits[0].crop.sample_token)->empty(), false);
  EXPECT_EQ(b.Stats()->audited_instances, static_cast<int64_t>(audits.size()));
  EXPECT_EQ(b.AuditsOfInstance(audits[3].key())->size(), 1u);
  // The pending crop is view 0 (pending, not held) and leases as before.
  EXPECT_EQ(b.GetItem(pending.audit_key)->state, CropState::kPending);
  auto leased = b.LeasePending(10, std::chrono::minutes(1));
  ASSERT_EQ(leased->size(), 1u);
  EXPECT_EQ((*leased)[0].crop.view_rank, 0);
  EXPECT_TRUE(b.CheckIntegrity().ok());
  bank->reset();
  auto c = Connection::Open(dir + "/" + ShardFileName(0, 1), OpenMode::kReadOnly, 1000);
  EXPECT_EQ(*SchemaVersionOf(**c), kSchemaVersion);
  EXPECT_EQ(*(*c)->QueryInt("SELECT count(*) FROM items WHERE chosen_of = audit_key"),
            static_cast<int64_t>(audits.size()));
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

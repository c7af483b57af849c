#include "storage/sqlite_floor.h"

#include <time.h>

#include <algorithm>
#include <chrono>
#include <filesystem>
#include <memory>

#include "core/shard.h"
#include "storage/row_codec.h"
#include "storage/schema.h"
#include "storage/shard_files.h"
#include "storage/shard_writers.h"
#include "storage/sqlite_db.h"

namespace visa::storage {
namespace {

using internal::Connection;
using internal::Stmt;

// The columns of the bank's `items` (schema.cc, v3), without a constraint beyond NOT NULL.
constexpr const char* kTable = R"sql(
CREATE TABLE items(
  id INTEGER PRIMARY KEY, audit_key TEXT NOT NULL, state INTEGER NOT NULL,
  attempts INTEGER NOT NULL, lease_expiry_ms INTEGER, error TEXT, created_ms INTEGER NOT NULL,
  scene_token TEXT NOT NULL, sample_token TEXT NOT NULL, annotation_class INTEGER,
  image_hash TEXT NOT NULL, crop BLOB NOT NULL, status INTEGER, cls INTEGER, confidence REAL,
  confusion_mask INTEGER, visibility INTEGER, reliability REAL, completed_ms INTEGER, audit BLOB,
  instance_key TEXT, view_rank INTEGER NOT NULL DEFAULT 0, priority INTEGER NOT NULL DEFAULT 0);
)sql";
constexpr const char* kBankIndexes = R"sql(
CREATE UNIQUE INDEX items_by_key ON items(audit_key);
CREATE INDEX items_lease ON items(state, priority DESC, id);
CREATE INDEX items_by_instance ON items(instance_key) WHERE instance_key IS NOT NULL;
CREATE INDEX items_by_scene ON items(scene_token);
CREATE INDEX items_by_sample ON items(sample_token);
)sql";

double CpuSeconds() {
  timespec t{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &t);
  return static_cast<double>(t.tv_sec) + static_cast<double>(t.tv_nsec) * 1e-9;
}

const std::string& InsertSql() {
  static const std::string k =
      "INSERT INTO items(audit_key, state, attempts, lease_expiry_ms, error, created_ms, " +
      internal::CropColumns() + ", " + internal::AuditColumns() +
      ") VALUES(?1, 2, ?2, NULL, ?3, ?4, " + internal::Placeholders(5, internal::kCropParams) +
      ", " + internal::Placeholders(5 + internal::kCropParams, internal::kAuditParams) + ")";
  return k;
}

// One shard's share of a round, in one transaction.
Status WriteShare(Connection& c, const std::vector<AuditRecord>& records,
                  const std::vector<size_t>& rows) {
  internal::WriteTxn txn(c);
  VISA_RETURN_IF_ERROR(txn.status());
  std::string crop_blob, audit_blob;
  for (size_t i : rows) {
    const AuditRecord& r = records[i];
    Stmt s = c.Prepare(InsertSql());
    s.BindTextRef(1, r.key());
    s.BindInt(2, r.attempts);
    if (r.error.empty()) {
      s.BindNull(3);
    } else {
      s.BindTextRef(3, r.error);
    }
    s.BindInt(4, r.created_unix_ms);
    internal::BindCrop(s, 5, r.crop, &crop_blob);
    internal::BindAudit(s, 5 + internal::kCropParams, r, &audit_blob);
    VISA_RETURN_IF_ERROR(s.Run("insert " + r.key()));
  }
  return txn.Commit();
}

}  // namespace

StatusOr<FloorTiming> MeasureInsertFloor(const std::string& dir,
                                         const std::vector<AuditRecord>& records,
                                         const InsertFloorOptions& o) {
  if (o.shards < 1) return Status::InvalidArgument("shards: must be >= 1");
  if (o.batch < 1) return Status::InvalidArgument("batch: must be >= 1");
  std::error_code ec;
  std::filesystem::remove_all(dir, ec);
  std::filesystem::create_directories(dir, ec);
  if (ec) return Status::Unavailable("cannot create " + dir + ": " + ec.message());
  std::vector<std::unique_ptr<Connection>> shards;
  for (uint32_t i = 0; i < o.shards; ++i) {
    const std::string path =
        (std::filesystem::path(dir) / internal::ShardFileName(i, o.shards)).string();
    auto c = Connection::Open(path, internal::OpenMode::kCreate, 5000);
    if (!c.ok()) return c.status();
    VISA_RETURN_IF_ERROR((*c)->Exec("PRAGMA synchronous=NORMAL"));
    VISA_RETURN_IF_ERROR((*c)->Exec(internal::kWriterPragmas));
    VISA_RETURN_IF_ERROR((*c)->Exec(kTable));
    if (o.indexes == FloorIndexes::kBank) VISA_RETURN_IF_ERROR((*c)->Exec(kBankIndexes));
    shards.push_back(std::move(c).value());
  }
  // Rounds are cut before the clock starts, as bank_bench cuts its batches.
  std::vector<std::vector<std::vector<size_t>>> rounds;
  for (size_t b = 0; b < records.size(); b += static_cast<size_t>(o.batch)) {
    std::vector<std::vector<size_t>> by_shard(o.shards);
    const size_t end = std::min(records.size(), b + static_cast<size_t>(o.batch));
    for (size_t i = b; i < end; ++i) by_shard[ShardOf(records[i].key(), o.shards)].push_back(i);
    rounds.push_back(std::move(by_shard));
  }
  const double cpu0 = CpuSeconds();
  const auto t0 = std::chrono::steady_clock::now();
  for (const auto& by_shard : rounds) {
    const std::vector<Status> status = internal::WriteShards<Status>(
        by_shard, [&](uint32_t sh) { return WriteShare(*shards[sh], records, by_shard[sh]); },
        [](const Status& st) { return st.ok(); }, Status::Ok());
    for (const Status& s : status) VISA_RETURN_IF_ERROR(s);
  }
  FloorTiming f;
  f.wall_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  f.cpu_seconds = CpuSeconds() - cpu0;
  return f;
}

StatusOr<FloorTiming> MeasureLookupFloor(const std::string& bank_dir, uint32_t shards,
                                         const std::vector<std::string>& keys) {
  if (shards < 1) return Status::InvalidArgument("shards: must be >= 1");
  static const std::string kSql =
      internal::SelectRecordSql() + " WHERE audit_key = ?1 AND status IS NOT NULL";
  std::vector<std::unique_ptr<Connection>> conns;
  for (uint32_t i = 0; i < shards; ++i) {
    const std::string path =
        (std::filesystem::path(bank_dir) / internal::ShardFileName(i, shards)).string();
    auto c = Connection::Open(path, internal::OpenMode::kReadOnly, 5000);
    if (!c.ok()) return c.status();
    VISA_RETURN_IF_ERROR((*c)->Exec(internal::kReaderPragmas));
    // One read transaction (a snapshot) for all the lookups, as the bank's readers hold one.
    VISA_RETURN_IF_ERROR((*c)->Exec("BEGIN"));
    StatusOr<int64_t> started = (*c)->QueryInt("SELECT count(*) FROM meta");
    if (!started.ok()) return started.status();
    conns.push_back(std::move(c).value());
  }
  size_t touched = 0;
  const double cpu0 = CpuSeconds();
  const auto t0 = std::chrono::steady_clock::now();
  for (const std::string& key : keys) {
    Stmt s = conns[ShardOf(key, shards)]->Prepare(kSql);
    s.BindTextRef(1, key);
    const internal::StepResult r = s.Step();
    if (r == internal::StepResult::kError) return s.error("look up " + key);
    if (r == internal::StepResult::kDone) return Status::NotFound("no audit for key '" + key + "'");
    // Columns as SelectRecordSql lists them: text and blobs by their bytes, numbers by value.
    for (int col : {0, 2, 4, 5, 7, 8, 16}) touched += s.BlobView(col).size();
    for (int col : {1, 3, 6, 9, 10, 12, 13, 15}) touched += static_cast<size_t>(s.Int(col));
    for (int col : {11, 14}) touched += s.Double(col) > 0.5;
  }
  FloorTiming f;
  f.wall_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  f.cpu_seconds = CpuSeconds() - cpu0;
  if (touched == 0) return Status::Internal("lookup floor read nothing");
  return f;
}

}  // namespace visa::storage

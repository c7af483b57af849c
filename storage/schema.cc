#include "storage/schema.h"

#include <string>

namespace visa::storage::internal {
namespace {

// Migration k (1-based) takes a shard from version k-1 to k. Never edit a released migration:
// add a new one. docs/storage.md explains each column.
constexpr const char* kMigrations[] = {
    // v1: the queue, the crop metadata and the audit share one row per key (`items`), so a
    // committed audit costs one row and one set of index entries; JPEG bytes live apart in
    // `images` and are dropped once the audit is committed.
    R"sql(
CREATE TABLE meta(
  name TEXT PRIMARY KEY,
  value ANY NOT NULL
) WITHOUT ROWID;

CREATE TABLE items(
  id INTEGER PRIMARY KEY,            -- enqueue order (FIFO leasing)
  audit_key TEXT NOT NULL UNIQUE,
  state INTEGER NOT NULL,            -- 0 pending, 1 leased, 2 done, 3 failed
  attempts INTEGER NOT NULL DEFAULT 0,
  lease_expiry_ms INTEGER,           -- set while leased
  error TEXT,                        -- last error; NULL = ''
  created_ms INTEGER NOT NULL,       -- when first queued
  -- the crop (core/records.h CropRecord): what is filtered on, then the rest packed
  scene_token TEXT NOT NULL,
  sample_token TEXT NOT NULL,
  annotation_class INTEGER,          -- ObjectClass index, NULL = none
  image_hash TEXT NOT NULL,
  crop BLOB NOT NULL,                -- packed crop fields (docs/storage.md)
  -- the audit (core/records.h AuditRecord); status NULL = not audited yet
  status INTEGER,                    -- AuditStatus
  cls INTEGER,                       -- ObjectClass index; NULL = invalid
  confidence REAL,                   -- NULL = invalid
  confusion_mask INTEGER,            -- bit c = class c among the confusions; NULL = invalid
  visibility INTEGER,                -- Visibility index; NULL = invalid
  reliability REAL,                  -- NULL = invalid
  completed_ms INTEGER,
  audit BLOB                         -- packed audit fields (docs/storage.md)
);
CREATE INDEX items_by_state ON items(state);
CREATE INDEX items_by_scene ON items(scene_token);
CREATE INDEX items_by_sample ON items(sample_token);

CREATE TABLE images(
  item_id INTEGER PRIMARY KEY,       -- items.id
  jpeg BLOB NOT NULL
);
)sql",
    // v2: the run log (one row per `visa audit` / server run, written to every shard).
    R"sql(
CREATE TABLE runs(
  run_id TEXT PRIMARY KEY,
  model TEXT NOT NULL,
  endpoint TEXT NOT NULL,
  prompt_version TEXT NOT NULL,
  started_ms INTEGER NOT NULL,
  ended_ms INTEGER,                  -- NULL while running (or when the run died)
  enqueued INTEGER NOT NULL DEFAULT 0,
  committed INTEGER NOT NULL DEFAULT 0,
  failed INTEGER NOT NULL DEFAULT 0
) WITHOUT ROWID;
)sql",
    // v3: views and priorities. A crop may be a further view of an instance (view_rank >= 1,
    // instance_key = the instance's audit key, NULL for view 0); the queue leases the highest
    // priority first, equal priorities in enqueue order (items_lease serves that order).
    R"sql(
ALTER TABLE items ADD COLUMN instance_key TEXT;
ALTER TABLE items ADD COLUMN view_rank INTEGER NOT NULL DEFAULT 0;
ALTER TABLE items ADD COLUMN priority INTEGER NOT NULL DEFAULT 0;
CREATE INDEX items_lease ON items(state, priority DESC, id);
DROP INDEX items_by_state;         -- items_lease's first column serves it
CREATE INDEX items_by_instance ON items(instance_key) WHERE instance_key IS NOT NULL;
)sql",
};

static_assert(sizeof(kMigrations) / sizeof(kMigrations[0]) == kSchemaVersion,
              "one migration per schema version");

}  // namespace

StatusOr<int> SchemaVersionOf(Connection& c) {
  StatusOr<int64_t> v = c.QueryInt("PRAGMA user_version");
  if (!v.ok()) return v.status();
  return static_cast<int>(*v);
}

Status MigrateTo(Connection& c, int target) {
  StatusOr<int> v = SchemaVersionOf(c);
  if (!v.ok()) return v.status();
  if (*v > target) {
    return Status::FailedPrecondition(c.path() + " has schema version " + std::to_string(*v) +
                                      ", newer than this program's " + std::to_string(target) +
                                      " (upgrade visa)");
  }
  for (int next = *v + 1; next <= target; ++next) {
    WriteTxn txn(c);
    VISA_RETURN_IF_ERROR(txn.status());
    // Another process may have migrated between our read and BEGIN IMMEDIATE.
    StatusOr<int> now = SchemaVersionOf(c);
    if (!now.ok()) return now.status();
    if (*now >= next) continue;
    VISA_RETURN_IF_ERROR(c.Exec(kMigrations[next - 1]));
    // PRAGMA takes no parameters; the value is a compile-time constant index, not input.
    VISA_RETURN_IF_ERROR(c.Exec(("PRAGMA user_version = " + std::to_string(next)).c_str()));
    VISA_RETURN_IF_ERROR(txn.Commit());
  }
  return Status::Ok();
}

}  // namespace visa::storage::internal

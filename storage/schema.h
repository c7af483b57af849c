// The on-disk schema of one shard file and its forward migrations (docs/storage.md describes
// the tables). The schema version is SQLite's `PRAGMA user_version`; migration k takes a shard
// from version k-1 to k, and every migration runs in its own write transaction, so a shard is
// always at exactly one version.
//
//   Status s = MigrateToCurrent(conn);   // 0 (new file) or older -> kSchemaVersion
//
// A shard newer than this code (user_version > kSchemaVersion) is FAILED_PRECONDITION: an
// old binary never writes a layout it does not know.
//
// Thread safety: functions of one connection. Internal to storage/.
#ifndef VISA_STORAGE_SCHEMA_H_
#define VISA_STORAGE_SCHEMA_H_

#include "core/status.h"
#include "storage/sqlite_db.h"

namespace visa::storage::internal {

// v1: meta, items (queue + crop + audit), images. v2: runs.
inline constexpr int kSchemaVersion = 3;

// Settings of a shard's writer connection (the bank's, and sqlite_floor.h's which mirrors it).
// An 8 MiB page cache holds the key-index pages of some 100,000 keys per shard (the pages
// random keys touch); beyond it pages come back through the memory map without a system call.
// The former 64 MiB cost more than it saved: every fresh page buffer is a page fault, and bulk
// inserts spent a third of their time in the kernel.
inline constexpr const char* kWriterPragmas =
    "PRAGMA cache_size=-8192; PRAGMA mmap_size=1073741824; PRAGMA wal_autocheckpoint=8192; "
    "PRAGMA journal_size_limit=67108864";

// Settings of a read connection: the file is mapped (no read system call per page) and the
// cache is larger.
inline constexpr const char* kReaderPragmas =
    "PRAGMA mmap_size=1073741824; PRAGMA cache_size=-16384";

// Brings the shard to `target` (default: the current version). Versions above `target` are
// an error. Test code passes a smaller target to build a shard as an older binary left it.
Status MigrateTo(Connection& c, int target = kSchemaVersion);

// The shard's user_version.
StatusOr<int> SchemaVersionOf(Connection& c);

}  // namespace visa::storage::internal

#endif  // VISA_STORAGE_SCHEMA_H_

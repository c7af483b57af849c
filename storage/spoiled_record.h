// Damage to a bank's files, for tests. SpoilStoredAudit: the packed audit of a key overwritten
// with bytes that do not decode, as a damaged row or a record an older version wrote past the
// bank's limits would read. OverwriteItemsPage: bytes of one leaf page of the items table
// overwritten on disk, as a torn or misdirected write leaves them; OverwriteMetaPage: the same
// of the meta table's page. The bank must be closed by
// every writer meanwhile (a reader may stay open).
//
//   ASSERT_TRUE(SpoilStoredAudit(dir, /*shard_count=*/2, key).ok());
//   StatusOr<DamagedPage> d = OverwriteItemsPage(shard_path, /*bytes=*/800);
//
// Errors: NOT_FOUND when the key has no row; the connection's (storage/sqlite_db.h) otherwise. Test
// support only (library visa::storage_testing). Thread safety: a pure function of the files.
#ifndef VISA_STORAGE_SPOILED_RECORD_H_
#define VISA_STORAGE_SPOILED_RECORD_H_

#include <cstdint>
#include <string>

#include "core/status.h"

namespace visa::storage {

Status SpoilStoredAudit(const std::string& bank_dir, uint32_t shard_count, const std::string& key);

struct DamagedPage {
  int64_t page = 0;   // its page number (1-based)
  int64_t cells = 0;  // the rows it held
};
// Overwrites the first `bytes` bytes (its header and cell pointers first) of the middle leaf
// page of the items table in the shard file at `path` with 0x5a. The file must hold everything
// (closed, no -wal). FAILED_PRECONDITION when it has fewer than 3 such pages.
StatusOr<DamagedPage> OverwriteItemsPage(const std::string& path, int bytes);
// Overwrites the first `bytes` bytes of the one page of the meta table (the shard's bank id,
// shard id, index and count) with 0x5a: the rest of the file stays readable.
// FAILED_PRECONDITION when meta spans more than one page.
StatusOr<DamagedPage> OverwriteMetaPage(const std::string& path, int bytes);

}  // namespace visa::storage

#endif  // VISA_STORAGE_SPOILED_RECORD_H_

// Damage to one stored audit, for tests: the packed audit of a key overwritten with bytes that
// do not decode, as a damaged row or a record an older version wrote past the bank's limits
// would read. The bank must be closed by every writer meanwhile (a reader may stay open).
//
//   ASSERT_TRUE(SpoilStoredAudit(dir, /*shard_count=*/2, key).ok());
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

}  // namespace visa::storage

#endif  // VISA_STORAGE_SPOILED_RECORD_H_

#include "storage/spoiled_record.h"

#include "core/shard.h"
#include "storage/shard_files.h"
#include "storage/sqlite_db.h"

namespace visa::storage {

Status SpoilStoredAudit(const std::string& bank_dir, uint32_t shard_count, const std::string& key) {
  const std::string path =
      bank_dir + "/" + internal::ShardFileName(ShardOfAuditKey(key, shard_count), shard_count);
  auto c = internal::Connection::Open(path, internal::OpenMode::kReadWrite, 5000);
  if (!c.ok()) return c.status();
  // The format byte, then a varint that never ends.
  internal::Stmt u = (*c)->Prepare("UPDATE items SET audit = x'01ffffffffff' WHERE audit_key = ?1");
  u.BindText(1, key);
  VISA_RETURN_IF_ERROR(u.Run("spoil the audit of " + key));
  if ((*c)->Changes() != 1) return Status::NotFound("no row for key '" + key + "' in " + path);
  return Status::Ok();
}

}  // namespace visa::storage

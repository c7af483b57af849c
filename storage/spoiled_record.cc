#include "storage/spoiled_record.h"

#include <fstream>
#include <vector>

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

StatusOr<DamagedPage> OverwriteItemsPage(const std::string& path, int bytes) {
  DamagedPage d;
  int64_t page_size = 0;
  {
    auto c = internal::Connection::Open(path, internal::OpenMode::kReadOnly, 5000);
    if (!c.ok()) return c.status();
    StatusOr<int64_t> ps = (*c)->QueryInt("PRAGMA page_size");
    if (!ps.ok()) return ps.status();
    page_size = *ps;
    internal::Stmt s = (*c)->Prepare(
        "SELECT pageno, ncell FROM dbstat WHERE name = 'items' AND pagetype = 'leaf' ORDER BY "
        "pageno");
    std::vector<DamagedPage> leaves;
    while (s.Step() == internal::StepResult::kRow) leaves.push_back({s.Int(0), s.Int(1)});
    if (leaves.size() < 3) {
      return Status::FailedPrecondition(path + ": " + std::to_string(leaves.size()) +
                                        " leaf pages of items, fewer than 3");
    }
    d = leaves[leaves.size() / 2];
  }
  if (bytes < 1 || bytes > page_size) return Status::InvalidArgument("bytes: not within a page");
  std::fstream f(path, std::ios::binary | std::ios::in | std::ios::out);
  f.seekp((d.page - 1) * page_size);
  f << std::string(static_cast<size_t>(bytes), '\x5a');
  f.close();
  if (!f) return Status::Internal("cannot write " + path);
  return d;
}

}  // namespace visa::storage

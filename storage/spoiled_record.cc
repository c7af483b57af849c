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

namespace {

// The leaf pages of `table` (dbstat), and the file's page size.
Status LeafPages(const std::string& path, const char* table, int64_t* page_size,
                 std::vector<DamagedPage>* leaves) {
  auto c = internal::Connection::Open(path, internal::OpenMode::kReadOnly, 5000);
  if (!c.ok()) return c.status();
  StatusOr<int64_t> ps = (*c)->QueryInt("PRAGMA page_size");
  if (!ps.ok()) return ps.status();
  *page_size = *ps;
  internal::Stmt s = (*c)->Prepare(
      "SELECT pageno, ncell FROM dbstat WHERE name = ?1 AND pagetype = 'leaf' ORDER BY pageno");
  s.BindText(1, table);
  while (s.Step() == internal::StepResult::kRow) leaves->push_back({s.Int(0), s.Int(1)});
  return Status::Ok();
}

Status Overwrite(const std::string& path, const DamagedPage& d, int64_t page_size, int bytes) {
  if (bytes < 1 || bytes > page_size) return Status::InvalidArgument("bytes: not within a page");
  std::fstream f(path, std::ios::binary | std::ios::in | std::ios::out);
  f.seekp((d.page - 1) * page_size);
  f << std::string(static_cast<size_t>(bytes), '\x5a');
  f.close();
  if (!f) return Status::Internal("cannot write " + path);
  return Status::Ok();
}

}  // namespace

StatusOr<DamagedPage> OverwriteItemsPage(const std::string& path, int bytes) {
  int64_t page_size = 0;
  std::vector<DamagedPage> leaves;
  VISA_RETURN_IF_ERROR(LeafPages(path, "items", &page_size, &leaves));
  if (leaves.size() < 3) {
    return Status::FailedPrecondition(path + ": " + std::to_string(leaves.size()) +
                                      " leaf pages of items, fewer than 3");
  }
  const DamagedPage d = leaves[leaves.size() / 2];
  VISA_RETURN_IF_ERROR(Overwrite(path, d, page_size, bytes));
  return d;
}

StatusOr<DamagedPage> OverwriteMetaPage(const std::string& path, int bytes) {
  int64_t page_size = 0;
  std::vector<DamagedPage> leaves;
  VISA_RETURN_IF_ERROR(LeafPages(path, "meta", &page_size, &leaves));
  if (leaves.size() != 1) {
    return Status::FailedPrecondition(path + ": " + std::to_string(leaves.size()) +
                                      " leaf pages of meta, not 1");
  }
  VISA_RETURN_IF_ERROR(Overwrite(path, leaves[0], page_size, bytes));
  return leaves[0];
}

}  // namespace visa::storage

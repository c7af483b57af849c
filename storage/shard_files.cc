#include "storage/shard_files.h"

#include <cstdio>
#include <filesystem>
#include <set>

namespace visa::storage::internal {

std::string ShardFileName(uint32_t index, uint32_t count) {
  char b[64];
  std::snprintf(b, sizeof b, "shard-%05u-of-%05u.sqlite", index, count);
  return b;
}

std::optional<ShardName> ParseShardFileName(const std::string& name) {
  unsigned i = 0, n = 0;
  int used = 0;
  if (name.size() != 27) return std::nullopt;
  if (std::sscanf(name.c_str(), "shard-%5u-of-%5u.sqlite%n", &i, &n, &used) != 2) {
    return std::nullopt;
  }
  if (used != 27 || n == 0 || i >= n || ShardFileName(i, n) != name) return std::nullopt;
  return ShardName{i, n};
}

StatusOr<std::vector<ShardName>> ListShardFiles(const std::string& dir) {
  std::error_code ec;
  if (!std::filesystem::is_directory(dir, ec)) {
    return Status::NotFound("no audit bank at " + dir + " (not a directory)");
  }
  std::vector<ShardName> out;
  for (const auto& e : std::filesystem::directory_iterator(dir, ec)) {
    if (auto s = ParseShardFileName(e.path().filename().string())) out.push_back(*s);
  }
  if (ec) return Status::Internal("cannot list " + dir + ": " + ec.message());
  return out;
}

StatusOr<uint32_t> CheckShardSet(const std::string& dir, const std::vector<ShardName>& files) {
  if (files.empty()) return Status::NotFound("no audit bank in " + dir + " (no shard files)");
  std::set<uint32_t> counts;
  for (const ShardName& f : files) counts.insert(f.count);
  if (counts.size() > 1) {
    std::string list;
    for (uint32_t c : counts) list += (list.empty() ? "" : ", ") + std::to_string(c);
    return Status::FailedPrecondition(dir + " mixes shard files of different banks (shard counts " +
                                      list + ")");
  }
  uint32_t n = *counts.begin();
  std::set<uint32_t> have;
  for (const ShardName& f : files) have.insert(f.index);
  for (uint32_t i = 0; i < n; ++i) {
    if (!have.count(i)) {
      return Status::FailedPrecondition("bank " + dir + " is incomplete: " + ShardFileName(i, n) +
                                        " is missing");
    }
  }
  return n;
}

}  // namespace visa::storage::internal

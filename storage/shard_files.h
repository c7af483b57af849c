// Names of the shard files of a bank directory: "shard-<i>-of-<N>.sqlite" with i and N as five
// decimal digits, e.g. "shard-00003-of-00016.sqlite". The count in the name lets a directory
// listing alone tell a mixed or incomplete bank; the count recorded inside each shard (meta
// table) is checked against the name on open.
//
// Thread safety: pure functions, plus a directory listing.
#ifndef VISA_STORAGE_SHARD_FILES_H_
#define VISA_STORAGE_SHARD_FILES_H_

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "core/status.h"

namespace visa::storage::internal {

inline constexpr uint32_t kMaxShards = 4096;

std::string ShardFileName(uint32_t index, uint32_t count);

struct ShardName {
  uint32_t index = 0, count = 0;
};
// The index and count of a shard file name; nullopt for any other name.
std::optional<ShardName> ParseShardFileName(const std::string& name);

// Shard files found in `dir` (other files are ignored). NOT_FOUND when `dir` does not exist.
StatusOr<std::vector<ShardName>> ListShardFiles(const std::string& dir);

// The shard count of the files found: FAILED_PRECONDITION when they disagree or one of
// 0..N-1 is missing; NOT_FOUND when there are none.
StatusOr<uint32_t> CheckShardSet(const std::string& dir, const std::vector<ShardName>& files);

}  // namespace visa::storage::internal

#endif  // VISA_STORAGE_SHARD_FILES_H_

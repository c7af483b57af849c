// The shard function of audit keys: FNV-1a 64-bit over the key's UTF-8 bytes, modulo the shard
// count. Stable forever: banks on disk and `--shard i/N` runs depend on it (pinned by tests).
//
//   ShardOf("e93e98b63d3b40209056d129dc53ceee", 16) -> a value in [0, 16)
//
// Thread safety: pure functions.
#ifndef VISA_CORE_SHARD_H_
#define VISA_CORE_SHARD_H_

#include <cstdint>
#include <string_view>

#include "core/view_key.h"

namespace visa {

// FNV-1a 64-bit: offset basis 0xcbf29ce484222325, prime 0x100000001b3.
uint64_t Fnv1a64(std::string_view bytes);

// The shard of `key` among `shard_count` shards. shard_count must be >= 1.
inline uint32_t ShardOf(std::string_view key, uint32_t shard_count) {
  return static_cast<uint32_t>(Fnv1a64(key) % shard_count);
}

// The shard of an audit key: the shard of its instance (InstanceKeyOfKey), so that every view
// of an instance lives with it. The same as ShardOf for a key without a view suffix.
inline uint32_t ShardOfAuditKey(std::string_view key, uint32_t shard_count) {
  return ShardOf(InstanceKeyOfKey(key), shard_count);
}

}  // namespace visa

#endif  // VISA_CORE_SHARD_H_

// How a batch is written across shards: shards are separate files with separate writers, so a
// big batch writes them on several threads at once. Shared by Bank::PutAudits and the insert
// floor (sqlite_floor.h), which must write exactly as the bank does.
//
//   std::vector<std::vector<size_t>> rows_of_shard = ...;   // a batch split by shard
//   std::vector<Status> r = WriteShards<Status>(
//       rows_of_shard, [&](uint32_t shard) { return WriteOne(shard); },
//       [](const Status& s) { return s.ok(); }, Status::Ok());
//
// Internal to storage/. Thread safety: `write` runs on several threads at once, each call for
// a different shard.
#ifndef VISA_STORAGE_SHARD_WRITERS_H_
#define VISA_STORAGE_SHARD_WRITERS_H_

#include <algorithm>
#include <atomic>
#include <cstdint>
#include <functional>
#include <thread>
#include <vector>

namespace visa::storage::internal {

// Rows of one shard's share from which the shards of a batch are written in parallel: a
// shard's transaction then takes milliseconds, against some 50 us to start a thread.
inline constexpr size_t kParallelShardRows = 128;

// Calls write(shard) for every shard with rows in `rows_of_shard` (index = shard) and returns
// the results in shard order (shards without rows have none; a shard not written after a
// failure has `unwritten`).
// In parallel (up to the core count) when two shards or more hold kParallelShardRows rows;
// else one after another in shard order, stopping after the first write that returns false.
template <typename Result>
std::vector<Result> WriteShards(const std::vector<std::vector<size_t>>& rows_of_shard,
                                const std::function<Result(uint32_t)>& write,
                                const std::function<bool(const Result&)>& ok,
                                const Result& unwritten) {
  std::vector<uint32_t> shards;
  size_t large = 0;
  for (uint32_t sh = 0; sh < rows_of_shard.size(); ++sh) {
    if (rows_of_shard[sh].empty()) continue;
    shards.push_back(sh);
    if (rows_of_shard[sh].size() >= kParallelShardRows) ++large;
  }
  std::vector<Result> results(shards.size(), unwritten);
  const size_t threads =
      large >= 2 ? std::min<size_t>(shards.size(), std::thread::hardware_concurrency()) : 1;
  if (threads > 1) {
    std::atomic<size_t> next{0};
    std::vector<std::thread> pool;
    for (size_t t = 0; t < threads; ++t) {
      pool.emplace_back([&] {
        for (size_t k; (k = next.fetch_add(1)) < shards.size();) results[k] = write(shards[k]);
      });
    }
    for (std::thread& t : pool) t.join();
  } else {
    for (size_t k = 0; k < shards.size(); ++k) {
      results[k] = write(shards[k]);
      if (!ok(results[k])) break;  // the shards after a failure are not written
    }
  }
  return results;
}

}  // namespace visa::storage::internal

#endif  // VISA_STORAGE_SHARD_WRITERS_H_

#include "audit/task_pool.h"

#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <set>

namespace visa::audit {
namespace {

TEST(TaskPoolTest, RunsEveryTaskOnAtMostItsThreads) {
  std::atomic<int> running{0}, most{0}, done{0};
  std::mutex mu;
  std::set<std::thread::id> ids;
  {
    TaskPool pool(3);
    EXPECT_EQ(pool.threads(), 3);
    for (int i = 0; i < 40; ++i) {
      pool.Run([&] {
        int now = ++running;
        int seen = most.load();
        while (now > seen && !most.compare_exchange_weak(seen, now)) {
        }
        std::this_thread::sleep_for(std::chrono::milliseconds(2));
        {
          std::lock_guard<std::mutex> lock(mu);
          ids.insert(std::this_thread::get_id());
        }
        --running;
        ++done;
      });
    }
  }  // the destructor runs what is queued
  EXPECT_EQ(done.load(), 40);
  EXPECT_LE(most.load(), 3);
  EXPECT_LE(ids.size(), 3u);
  EXPECT_EQ(ids.count(std::this_thread::get_id()), 0u);
}

TEST(TaskPoolTest, ATaskMayQueueAnother) {
  std::atomic<int> done{0};
  {
    TaskPool pool(1);
    pool.Run([&] {
      pool.Run([&] { ++done; });
      ++done;
    });
    while (done.load() < 2) std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  EXPECT_EQ(done.load(), 2);
}

}  // namespace
}  // namespace visa::audit

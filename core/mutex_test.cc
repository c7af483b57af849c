#include "core/mutex.h"

#include <gtest/gtest.h>

#include <thread>
#include <vector>

namespace visa {
namespace {

struct Counter {
  Mutex mu;
  CondVar cv;
  int value VISA_GUARDED_BY(mu) = 0;
};

TEST(MutexTest, GuardsACounterAcrossThreads) {
  Counter c;
  std::vector<std::thread> threads;
  for (int t = 0; t < 4; ++t) {
    threads.emplace_back([&c] {
      for (int i = 0; i < 10000; ++i) {
        MutexLock lock(&c.mu);
        ++c.value;
      }
    });
  }
  for (std::thread& t : threads) t.join();
  MutexLock lock(&c.mu);
  EXPECT_EQ(c.value, 40000);
}

TEST(MutexTest, CondVarWakesAWaiterAndTimesOut) {
  Counter c;
  std::thread producer([&c] {
    MutexLock lock(&c.mu);
    c.value = 7;
    c.cv.NotifyAll();
  });
  {
    MutexLock lock(&c.mu);
    while (c.value == 0) c.cv.Wait(&c.mu);
    EXPECT_EQ(c.value, 7);
    // Nobody notifies again: the timed wait returns false and still holds the lock.
    EXPECT_FALSE(c.cv.WaitFor(&c.mu, std::chrono::milliseconds(20)));
    c.value = 8;
  }
  producer.join();
  // Every lock was released: the mutex is free again.
  if (c.mu.TryLock()) {
    c.mu.Unlock();
  } else {
    ADD_FAILURE() << "the mutex is still held";
  }
}

}  // namespace
}  // namespace visa

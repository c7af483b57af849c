// One background thread that calls registered functions about every 50 ms: the clock of the
// server-streaming RPCs (WatchProgress, Health.Watch), so that a watching client costs a
// registration, not a thread.
//
//   Ticker t;
//   uint64_t id = t.Add([&](std::chrono::steady_clock::time_point now) { ... });
//   t.Remove(id);   // after it returns, the function is not running and never runs again
//
// A function must be quick and must not call Add or Remove. Thread safety: Add and Remove are
// safe from any thread (but not from inside a ticked function).
#ifndef VISA_SERVER_TICKER_H_
#define VISA_SERVER_TICKER_H_

#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <functional>
#include <map>
#include <mutex>
#include <thread>

#include "core/thread_annotations.h"

namespace visa::server {

class Ticker {
 public:
  using Fn = std::function<void(std::chrono::steady_clock::time_point)>;
  explicit Ticker(std::chrono::milliseconds period = std::chrono::milliseconds(50));
  ~Ticker();  // stops the thread; registered functions are dropped
  Ticker(const Ticker&) = delete;
  Ticker& operator=(const Ticker&) = delete;

  uint64_t Add(Fn fn) VISA_EXCLUDES(mu_);
  void Remove(uint64_t id);  // also from a ticked function, with mu_ held (recursive)

 private:
  // std::recursive_mutex as a capability of the thread-safety analysis (which does not follow
  // a re-entry: Remove from a ticked function is a call through a std::function). lock() and
  // unlock() for std::condition_variable_any.
  class VISA_CAPABILITY("mutex") RecursiveMutex {
   public:
    void lock() VISA_ACQUIRE() { mu_.lock(); }
    void unlock() VISA_RELEASE() { mu_.unlock(); }

   private:
    std::recursive_mutex mu_;
  };
  // Holds a RecursiveMutex for its scope.
  class VISA_SCOPED_CAPABILITY Hold {
   public:
    explicit Hold(RecursiveMutex* mu) VISA_ACQUIRE(mu) : mu_(mu) { mu_->lock(); }
    ~Hold() VISA_RELEASE() { mu_->unlock(); }
    Hold(const Hold&) = delete;
    Hold& operator=(const Hold&) = delete;

   private:
    RecursiveMutex* const mu_;
  };

  void Run() VISA_EXCLUDES(mu_);
  const std::chrono::milliseconds period_;
  RecursiveMutex mu_;  // held while the functions run (recursive: a Remove from a tick)
  std::condition_variable_any cv_;
  std::map<uint64_t, Fn> fns_ VISA_GUARDED_BY(mu_);  // an empty Fn is removed after the tick
  uint64_t next_id_ VISA_GUARDED_BY(mu_) = 1;
  bool stop_ VISA_GUARDED_BY(mu_) = false;
  bool ticking_ VISA_GUARDED_BY(mu_) = false;
  std::thread thread_;
};

}  // namespace visa::server

#endif  // VISA_SERVER_TICKER_H_

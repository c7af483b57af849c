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

namespace visa::server {

class Ticker {
 public:
  using Fn = std::function<void(std::chrono::steady_clock::time_point)>;
  explicit Ticker(std::chrono::milliseconds period = std::chrono::milliseconds(50));
  ~Ticker();  // stops the thread; registered functions are dropped
  Ticker(const Ticker&) = delete;
  Ticker& operator=(const Ticker&) = delete;

  uint64_t Add(Fn fn);
  void Remove(uint64_t id);

 private:
  void Run();
  const std::chrono::milliseconds period_;
  std::recursive_mutex mu_;  // held while the functions run (recursive: a Remove from a tick)
  std::condition_variable_any cv_;
  std::map<uint64_t, Fn> fns_;  // guarded by mu_; an empty Fn is removed after the tick
  uint64_t next_id_ = 1;        // guarded by mu_
  bool stop_ = false;           // guarded by mu_
  bool ticking_ = false;        // guarded by mu_
  std::thread thread_;
};

}  // namespace visa::server

#endif  // VISA_SERVER_TICKER_H_

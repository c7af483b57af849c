// WatchProgress's figures, computed once for every watcher: while any watcher is subscribed, one
// thread of the board runs the count query every (shortest interval a watcher asked for), and
// each watcher's tick copies the latest figures. So 600 watchers cost one query per interval,
// not 600, and the query never runs on the Ticker's thread or under a lock that opening or
// closing a stream needs (a watcher's tick takes the board's mutex only to copy the figures).
//
//   ProgressBoard board([&](v1::Progress* p) { return service.FillProgress(p); });
//   uint64_t since = board.Subscribe(std::chrono::milliseconds(1000));
//   Status s;
//   v1::Progress p;
//   if (board.Latest(since, &s, &p)) ...   // figures computed after the watcher came, if any yet
//   board.Unsubscribe(std::chrono::milliseconds(1000));
//
// A new watcher's first figures are those of the query under way, of one finished less than
// kFreshFor ago, or of a query the subscription starts at once. Figures are at most one
// interval (plus one query) old. Errors: the fill's Status is handed out with the figures.
// Ownership: the fill's captures must outlive the board. Thread safety: every method may be
// called from any thread; the fill runs on the board's thread, one call at a time.
#ifndef VISA_SERVER_PROGRESS_BOARD_H_
#define VISA_SERVER_PROGRESS_BOARD_H_

#include <atomic>
#include <chrono>
#include <cstdint>
#include <functional>
#include <set>
#include <thread>

#include "core/mutex.h"
#include "core/status.h"
#include "visa/v1/audit_service.pb.h"

namespace visa::server {

class ProgressBoard {
 public:
  using Fill = std::function<Status(v1::Progress*)>;
  using Clock = std::chrono::steady_clock;
  static constexpr std::chrono::milliseconds kFreshFor{100};

  explicit ProgressBoard(Fill fill);
  ~ProgressBoard();  // waits for a query under way, then stops the thread
  ProgressBoard(const ProgressBoard&) = delete;
  ProgressBoard& operator=(const ProgressBoard&) = delete;

  // A watcher that sends every `interval` (> 0). Returns what Latest takes as `since`.
  uint64_t Subscribe(std::chrono::milliseconds interval) VISA_EXCLUDES(mu_);
  // Once per Subscribe, with the same interval.
  void Unsubscribe(std::chrono::milliseconds interval) VISA_EXCLUDES(mu_);
  // The latest figures and the fill's Status, when computed after Subscribe gave `since`.
  bool Latest(uint64_t since, Status* status, v1::Progress* out) const VISA_EXCLUDES(mu_);
  // How many times the fill ran (for tests and benchmarks).
  int64_t computations() const { return computations_.load(); }

 private:
  void Run() VISA_EXCLUDES(mu_);

  const Fill fill_;
  mutable Mutex mu_;
  CondVar cv_;
  std::multiset<int64_t> intervals_ms_ VISA_GUARDED_BY(mu_);  // one per subscribed watcher
  uint64_t generation_ VISA_GUARDED_BY(mu_) = 0;              // fills finished
  bool computing_ VISA_GUARDED_BY(mu_) = false;
  bool want_now_ VISA_GUARDED_BY(mu_) = false;  // a new watcher found no fresh figures
  bool stop_ VISA_GUARDED_BY(mu_) = false;
  Clock::time_point started_ VISA_GUARDED_BY(mu_);  // when the last finished fill started
  Status status_ VISA_GUARDED_BY(mu_);
  v1::Progress progress_ VISA_GUARDED_BY(mu_);
  std::atomic<int64_t> computations_{0};
  std::thread thread_;  // last: starts once the rest is built
};

}  // namespace visa::server

#endif  // VISA_SERVER_PROGRESS_BOARD_H_

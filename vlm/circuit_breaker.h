// The circuit breaker of one VLM endpoint. Closed: gets work. After `threshold` consecutive
// failures that say the endpoint is unhealthy, it opens for a cool-down (doubling on each
// re-open up to a maximum); when the cool-down ends, the owner probes the endpoint
// (GET /models). A good probe closes it on trial: the failure count stays one below the
// threshold, so a single further failure re-opens it; a real success clears the count and
// the cool-down.
//
//   CircuitBreaker b(5, 1000, 60000);
//   if (b.OnFailure(now)) log("opened");
//   if (b.ProbeDue(now)) { b.OnProbeStarted(); ...; b.OnProbeResult(ok, now); }
//
// Thread safety: not thread safe (owned by the client's event loop). Time is passed in.
#ifndef VISA_VLM_CIRCUIT_BREAKER_H_
#define VISA_VLM_CIRCUIT_BREAKER_H_

#include <chrono>
#include <cstdint>
#include <string_view>

namespace visa::vlm {

enum class BreakerState : uint8_t {
  kClosed = 0,  // gets work
  kOpen,        // paused until its cool-down ends
  kProbing,     // a GET /models probe is in flight
};
std::string_view BreakerStateName(BreakerState s);  // "closed", "open", "probing"

class CircuitBreaker {
 public:
  using Clock = std::chrono::steady_clock;

  CircuitBreaker(int threshold, int open_ms, int max_open_ms);

  BreakerState state() const { return state_; }
  bool AllowsWork() const { return state_ == BreakerState::kClosed; }
  int consecutive_failures() const { return failures_; }
  int64_t opens() const { return opens_; }
  Clock::time_point open_until() const { return open_until_; }

  void OnSuccess();
  // A failure that counts against the endpoint. True when it opened the breaker.
  bool OnFailure(Clock::time_point now);
  // Open and its cool-down has ended.
  bool ProbeDue(Clock::time_point now) const;
  void OnProbeStarted();
  // ok: closes on trial. Otherwise re-opens with a doubled cool-down.
  void OnProbeResult(bool ok, Clock::time_point now);
  // Opens now whatever the count (an endpoint found unreachable at start): probed when the
  // cool-down ends, and closed on trial by a good probe as after any opening.
  void ForceOpen(Clock::time_point now);

 private:
  void Open(Clock::time_point now);

  int threshold_;
  int initial_open_ms_;
  int max_open_ms_;
  int next_open_ms_;
  BreakerState state_ = BreakerState::kClosed;
  int failures_ = 0;
  int64_t opens_ = 0;
  Clock::time_point open_until_{};
};

}  // namespace visa::vlm

#endif  // VISA_VLM_CIRCUIT_BREAKER_H_

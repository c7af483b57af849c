#include "vlm/circuit_breaker.h"

#include <algorithm>

namespace visa::vlm {

std::string_view BreakerStateName(BreakerState s) {
  switch (s) {
    case BreakerState::kClosed:
      return "closed";
    case BreakerState::kOpen:
      return "open";
    case BreakerState::kProbing:
      return "probing";
  }
  return "?";
}

CircuitBreaker::CircuitBreaker(int threshold, int open_ms, int max_open_ms)
    : threshold_(std::max(1, threshold)),
      initial_open_ms_(std::max(1, open_ms)),
      max_open_ms_(std::max(initial_open_ms_, max_open_ms)),
      next_open_ms_(initial_open_ms_) {}

void CircuitBreaker::OnSuccess() {
  failures_ = 0;
  next_open_ms_ = initial_open_ms_;
}

bool CircuitBreaker::OnFailure(Clock::time_point now) {
  ++failures_;
  if (state_ != BreakerState::kClosed || failures_ < threshold_) return false;
  Open(now);
  return true;
}

bool CircuitBreaker::ProbeDue(Clock::time_point now) const {
  return state_ == BreakerState::kOpen && now >= open_until_;
}

void CircuitBreaker::OnProbeStarted() { state_ = BreakerState::kProbing; }

void CircuitBreaker::OnProbeResult(bool ok, Clock::time_point now) {
  if (ok) {
    state_ = BreakerState::kClosed;
    failures_ = threshold_ - 1;
    return;
  }
  Open(now);
}

void CircuitBreaker::ForceOpen(Clock::time_point now) {
  failures_ = threshold_;
  Open(now);
}

void CircuitBreaker::Open(Clock::time_point now) {
  state_ = BreakerState::kOpen;
  ++opens_;
  open_until_ = now + std::chrono::milliseconds(next_open_ms_);
  next_open_ms_ = std::min(max_open_ms_, next_open_ms_ * 2);
}

}  // namespace visa::vlm

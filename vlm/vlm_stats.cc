#include "vlm/vlm_stats.h"

#include <algorithm>
#include <utility>

namespace visa::vlm {
namespace {

constexpr size_t kLatencyRing = 1024;

double Percentile(std::vector<double> v, double p) {
  if (v.empty()) return 0;
  size_t k = static_cast<size_t>(p * static_cast<double>(v.size() - 1) + 0.5);
  std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(k), v.end());
  return v[k];
}

}  // namespace

void StatsBook::AddEndpoint(const std::string& display, int max_in_flight) {
  Figures f;
  f.s.base_url = display;
  f.s.max_in_flight = max_in_flight;
  MutexLock lock(&mu_);
  figures_.push_back(std::move(f));
}

void StatsBook::SetInFlight(size_t i, int in_flight) {
  MutexLock lock(&mu_);
  figures_[i].s.in_flight = in_flight;
}

void StatsBook::SetBreakerLocked(Figures& f, const CircuitBreaker& b) {
  f.s.breaker = b.state();
  f.s.breaker_opens = b.opens();
  f.s.consecutive_failures = b.consecutive_failures();
}

void StatsBook::SetBreaker(size_t i, const CircuitBreaker& b) {
  MutexLock lock(&mu_);
  SetBreakerLocked(figures_[i], b);
}

void StatsBook::SetLastError(size_t i, const std::string& why) {
  MutexLock lock(&mu_);
  figures_[i].s.last_error = why;
}

void StatsBook::OnSucceeded(size_t i, int in_flight, std::optional<double> latency_ms) {
  MutexLock lock(&mu_);
  Figures& fig = figures_[i];
  fig.s.in_flight = in_flight;
  ++fig.s.succeeded;
  fig.s.consecutive_failures = 0;
  if (!latency_ms) return;
  fig.latency_sum += *latency_ms;
  if (fig.ring.size() < kLatencyRing) {
    fig.ring.push_back(*latency_ms);
  } else {
    fig.ring[fig.ring_next] = *latency_ms;
    fig.ring_next = (fig.ring_next + 1) % kLatencyRing;
  }
}

void StatsBook::OnFailedAttempt(size_t i, int in_flight, bool retried, bool permanent,
                                const CircuitBreaker& b, const std::string& why) {
  MutexLock lock(&mu_);
  Figures& fig = figures_[i];
  fig.s.in_flight = in_flight;
  ++fig.s.failed_attempts;
  if (retried) ++fig.s.retried;
  if (permanent) ++fig.s.permanent_failures;
  SetBreakerLocked(fig, b);
  fig.s.last_error = why;
}

void StatsBook::OnFinished(const VlmResult& r) {
  MutexLock lock(&mu_);
  if (r.status.ok()) {
    ++totals_.succeeded;
  } else if (r.status.code() == StatusCode::kCancelled) {
    ++totals_.cancelled;
  } else if (r.permanent) {
    ++totals_.failed_permanent;
  } else {
    ++totals_.failed_retryable;
  }
}

ClientStats StatsBook::Snapshot(int64_t submitted, int outstanding) const {
  ClientStats out;
  MutexLock lock(&mu_);
  out = totals_;
  out.submitted = submitted;
  out.outstanding = outstanding;
  for (const Figures& f : figures_) {
    EndpointStats s = f.s;
    s.mean_latency_ms = s.succeeded > 0 ? f.latency_sum / static_cast<double>(s.succeeded) : 0;
    s.p50_latency_ms = Percentile(f.ring, 0.5);
    s.p95_latency_ms = Percentile(f.ring, 0.95);
    out.endpoints.push_back(std::move(s));
  }
  return out;
}

}  // namespace visa::vlm

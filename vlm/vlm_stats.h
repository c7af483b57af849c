// The figures VlmClient::Stats() reports: per endpoint (in flight, attempts, latencies, breaker)
// and the totals of finished requests, kept under a mutex of their own so that Stats() from any
// thread never waits for the event loop's work. Internal to visa::vlm (VlmClient is the
// interface).
//
//   StatsBook book;
//   book.AddEndpoint("http://gpu1:8000/v1", 64);        // before the loop starts
//   book.OnSucceeded(0, /*in_flight=*/3, 840.0);        // on the event-loop thread
//   ClientStats s = book.Snapshot(submitted, outstanding);  // from any thread
//
// Thread safety: every method is safe from any thread (each takes the book's mutex once).
#ifndef VISA_VLM_VLM_STATS_H_
#define VISA_VLM_VLM_STATS_H_

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "core/mutex.h"
#include "vlm/circuit_breaker.h"
#include "vlm/vlm_client.h"

namespace visa::vlm {

class StatsBook {
 public:
  // Endpoint `i` is the i-th added.
  void AddEndpoint(const std::string& display, int max_in_flight) VISA_EXCLUDES(mu_);

  void SetInFlight(size_t i, int in_flight) VISA_EXCLUDES(mu_);
  void SetBreaker(size_t i, const CircuitBreaker& b) VISA_EXCLUDES(mu_);
  void SetLastError(size_t i, const std::string& why) VISA_EXCLUDES(mu_);
  // An attempt answered 200: `latency_ms` when its answer was read (an oversized one has none
  // and adds to no latency figure).
  void OnSucceeded(size_t i, int in_flight, std::optional<double> latency_ms) VISA_EXCLUDES(mu_);
  // An attempt failed; `b` is the endpoint's breaker after the failure was counted.
  void OnFailedAttempt(size_t i, int in_flight, bool retried, bool permanent,
                       const CircuitBreaker& b, const std::string& why) VISA_EXCLUDES(mu_);
  // A request is done: counted by its outcome.
  void OnFinished(const VlmResult& r) VISA_EXCLUDES(mu_);

  ClientStats Snapshot(int64_t submitted, int outstanding) const VISA_EXCLUDES(mu_);

 private:
  struct Figures {
    EndpointStats s;
    double latency_sum = 0;
    std::vector<double> ring;  // last successful latencies
    size_t ring_next = 0;
  };
  void SetBreakerLocked(Figures& f, const CircuitBreaker& b) VISA_REQUIRES(mu_);

  mutable Mutex mu_;
  std::vector<Figures> figures_ VISA_GUARDED_BY(mu_);
  ClientStats totals_ VISA_GUARDED_BY(mu_);  // counters only
};

}  // namespace visa::vlm

#endif  // VISA_VLM_VLM_STATS_H_

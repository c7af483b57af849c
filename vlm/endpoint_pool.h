// The VLM client's endpoints: their in-flight counts and limits, their circuit breakers and the
// GET /models probes that close them again, the start-up model check, and the choice of the
// endpoint a request goes to (the fewest in flight among those with a closed breaker and room).
// Internal to visa::vlm (VlmClient is the interface).
//
//   EndpointPool pool(options, headers, &stats, &log);
//   VISA_RETURN_IF_ERROR(pool.CheckModels(options.open_unreachable_at_start));  // at Create
//   int e = pool.Pick();                      // on the event loop: -1 when none has room
//   pool.StartProbes(now, multi, &easy_pool); // breakers whose cool-down has ended
//
// Ownership: borrows the options, headers, stats and log (the client's, outliving it); owns
// its probe transfers while they run (given back to the EasyPool when done or cancelled).
// Thread safety: event-loop thread only (CheckModels: before the loop starts), except
// Capacity(), an atomic read safe from any thread.
#ifndef VISA_VLM_ENDPOINT_POOL_H_
#define VISA_VLM_ENDPOINT_POOL_H_

#include <curl/curl.h>

#include <atomic>
#include <memory>
#include <string>
#include <vector>

#include "core/status.h"
#include "vlm/circuit_breaker.h"
#include "vlm/transfer.h"
#include "vlm/vlm_client.h"
#include "vlm/vlm_stats.h"

namespace visa::vlm {

struct Endpoint {
  std::string base;        // as configured, without trailing '/'
  std::string display;     // credentials removed
  std::string chat_url;    // base + "/chat/completions"
  std::string models_url;  // base + "/models"
  int limit = 1;
  int in_flight = 0;
  CircuitBreaker breaker{5, 1000, 60000};
  CURL* probe = nullptr;  // in flight when not null
  BodySink probe_body;
  char probe_errbuf[CURL_ERROR_SIZE] = {};
};

class EndpointPool {
 public:
  // One endpoint per options.endpoints entry, each added to `stats` in that order; every
  // breaker closed.
  EndpointPool(const VlmClientOptions& options, curl_slist* headers, StatsBook* stats,
               const ClientLog* log);
  EndpointPool(const EndpointPool&) = delete;
  EndpointPool& operator=(const EndpointPool&) = delete;

  int size() const { return static_cast<int>(endpoints_.size()); }
  Endpoint& at(int i) { return *endpoints_[static_cast<size_t>(i)]; }

  // Checks every endpoint's model list (blocking). With open_unreachable, an endpoint that
  // cannot be reached starts with its breaker open (probed by the loop) instead of failing.
  Status CheckModels(bool open_unreachable);

  // The sum of max_in_flight over the endpoints whose breaker lets work through.
  int Capacity() const { return capacity_.load(); }
  // Recomputes Capacity() from the breakers (after one changed).
  void UpdateCapacity();
  // The endpoint with room and a closed breaker that has the fewest in flight (ties: the one
  // after the last picked); -1 when none.
  int Pick();
  // The earliest end of an open breaker's cool-down, if before `next`; else `next`.
  Clock::time_point NextCoolDownEnd(Clock::time_point next) const;

  // Starts a GET /models probe of every endpoint whose cool-down has ended.
  void StartProbes(Clock::time_point now, CURLM* multi, EasyPool* easy);
  // If `easy` is an endpoint's probe: forgets it there and returns the endpoint; else -1.
  int TakeProbe(CURL* easy);
  // The probe of endpoint `i` ended (its handle already back in the pool): closes the breaker
  // on trial when the model is listed, re-opens it otherwise.
  void OnProbeDone(int i, CURLcode rc, int http, Clock::time_point now);
  // Stops every probe in flight (at shutdown).
  void CancelProbes(CURLM* multi, EasyPool* easy);
  // Copies endpoint `i`'s breaker figures into the stats.
  void SetBreakerFigures(int i);

 private:
  const VlmClientOptions& options_;
  curl_slist* const headers_;
  StatsBook* const stats_;
  const ClientLog* const log_;
  std::vector<std::unique_ptr<Endpoint>> endpoints_;
  std::atomic<int> capacity_{0};
  int rotate_ = 0;
};

}  // namespace visa::vlm

#endif  // VISA_VLM_ENDPOINT_POOL_H_

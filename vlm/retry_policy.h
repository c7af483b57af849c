// What the VLM client does with a failed attempt: which failures are retried, how long to wait
// (exponential backoff with jitter, never less than the server's Retry-After), and which ones
// count against an endpoint's circuit breaker.
//
//   FailureClass f = ClassifyHttpStatus(503);  // {kUnavailable, retryable, counts for breaker}
//   Backoff b(250, 20000, seed);
//   int wait_ms = b.DelayMs(/*attempts_made=*/1, ParseRetryAfterMs("2", now), 120000);
//
// Thread safety: the functions are pure; a Backoff is not thread safe (one per event loop).
#ifndef VISA_VLM_RETRY_POLICY_H_
#define VISA_VLM_RETRY_POLICY_H_

#include <cstdint>
#include <ctime>
#include <optional>
#include <random>
#include <string_view>

#include "core/status.h"

namespace visa::vlm {

struct FailureClass {
  StatusCode code = StatusCode::kUnknown;
  bool retryable = false;
  bool counts_for_breaker = false;  // says the endpoint itself is unhealthy
};

// For an HTTP status other than 200. Retryable: 408, 429, 500, 502, 503, 504 (and other 5xx
// except 501). Permanent: 400, 422 (INVALID_ARGUMENT), 401, 403, 404, 501 and other 4xx.
// 429 is retryable but does not count for the breaker (the endpoint is alive, only busy).
FailureClass ClassifyHttpStatus(int http_status);

// For a libcurl error (a CURLcode). Timeouts (DEADLINE_EXCEEDED) and connection errors
// (refused, reset, dropped mid-answer, nothing received, DNS: UNAVAILABLE) are retryable and
// count for the breaker; anything else (bad URL, unsupported protocol, TLS setup) is
// permanent FAILED_PRECONDITION.
FailureClass ClassifyTransportError(int curl_code);

// The wait a Retry-After header asks for: delta-seconds ("3") or an HTTP-date; nullopt when
// absent or unreadable. A date in the past reads as 0.
std::optional<int64_t> ParseRetryAfterMs(std::string_view value, std::time_t now_unix);

class Backoff {
 public:
  Backoff(int initial_ms, int max_ms, uint64_t seed);
  // The wait before the next attempt after `attempts_made` (>= 1) failed attempts:
  // min(max, initial * 2^(attempts_made-1)) * U[0.5, 1], or, when the server asked for longer,
  // its Retry-After (capped at max_retry_after_ms) plus up to 10% jitter.
  int64_t DelayMs(int attempts_made, std::optional<int64_t> retry_after_ms,
                  int64_t max_retry_after_ms);

 private:
  int initial_ms_;
  int max_ms_;
  std::mt19937_64 rng_;
};

}  // namespace visa::vlm

#endif  // VISA_VLM_RETRY_POLICY_H_

// The VLM client: sends crops to one or more OpenAI-compatible chat endpoints (vLLM serving
// Qwen3-VL) and hands back the answers, keeping every endpoint saturated and surviving what an
// endpoint does under load (the faults and what each does: docs/reliability.md, section 5).
//
// One request is `POST {base_url}/chat/completions` with the crop as a base64 data URL (JPEG or
// PNG) and the prompt text, greedy decoding (temperature 0, max_tokens 340, a fixed seed) and, when
// a JSON schema is configured, `response_format: {"type": "json_schema", ...}`.
//
// Scheduling: each endpoint has its own in-flight limit; a request goes to the endpoint with
// the fewest requests in flight among those whose circuit breaker is closed. Connections are
// kept alive and reused (one libcurl multi handle, driven by the client's own event-loop
// thread). Each attempt has a connect timeout and a total timeout.
//
// Retries: 429, 500, 502, 503, 504, 408, timeouts and connection errors are retried with
// exponential backoff and jitter, waiting at least the server's Retry-After, up to
// `max_attempts` attempts. 400, 401, 403, 404, 422 (and other 4xx, and 501) are permanent: no
// retry, the server's message is kept. A 200 answer is a success whatever its content: a
// truncated answer (finish_reason "length") or a malformed JSON is core's canonicalization's
// business, not a transport error. An answer body is read up to max_response_bytes and no
// further (VlmResult::oversized).
//
// Circuit breaker: after `breaker_failure_threshold` consecutive retryable failures (not 429)
// an endpoint is paused ("open") for a cool-down that doubles on each re-open; then it is probed
// with `GET {base_url}/models`; when the probe answers 200 listing the model, the endpoint gets
// work again, on trial (one more failure re-opens it).
//
// At start (Create), `GET {base_url}/models` of every endpoint must list the configured model;
// otherwise Create fails naming the endpoint and what it serves (an unreachable endpoint may
// start with its breaker open instead: open_unreachable_at_start).
//
// Usage (the audit server's worker loop):
//   VlmClientOptions o;
//   o.endpoints = {{"http://gpu1:8000/v1", 64}, {"http://gpu2:8000/v1", 64}};
//   o.api_key_env = "VISA_VLM_API_KEY";
//   StatusOr<std::unique_ptr<VlmClient>> c = VlmClient::Create(o);
//   if (!c.ok()) return c.status();
//   while (running) {
//     int n = (*c)->FreeCapacity();          // lease at most this many crops
//     for (Crop& crop : Lease(n)) {
//       Status s = (*c)->Submit({crop.key, crop.jpeg, prompt}, [](VlmResult r) { Commit(r); });
//     }
//     WaitForACompletionOrTimeout();
//   }
//   (*c)->Shutdown(std::chrono::seconds(30));  // finish in-flight work or cancel it
//
// Ownership: the client owns its thread, its libcurl handles and copies of every request.
// Errors: Create returns a Status; per-request failures arrive in VlmResult::status.
// Security: the API key is only ever put in the Authorization header; it is never logged,
// never part of a result, a Status message or EndpointStats. Base URLs in results, stats and
// log lines have any user:password removed.
//
// Thread safety: every public method of VlmClient is safe to call from any thread at the same
// time, except that Shutdown() and the destructor must not be called from a `done` callback.
// `done` callbacks run on the client's event-loop thread, one at a time: they must be quick
// (hand the result to a queue, or commit a small batch) and may call Submit(), FreeCapacity()
// and Stats(), but never Call() or Shutdown().
#ifndef VISA_VLM_VLM_CLIENT_H_
#define VISA_VLM_VLM_CLIENT_H_

#include <chrono>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "core/status.h"
#include "vlm/circuit_breaker.h"  // BreakerState

namespace visa::vlm {

struct EndpointOptions {
  std::string base_url;    // e.g. "http://gpu1:8000/v1" (a trailing '/' is ignored)
  int max_in_flight = 32;  // requests on this endpoint at once, >= 1
};

struct VlmClientOptions {
  std::vector<EndpointOptions> endpoints;  // at least one
  std::string model = "Qwen/Qwen3-VL-8B-Instruct";

  // The API key, sent as "Authorization: Bearer <key>": from the environment variable named
  // here, or from a file (its first line, surrounding whitespace trimmed). At most one of the
  // two; neither = no Authorization header. A named but unset/empty source is an error.
  std::string api_key_env;
  std::string api_key_file;

  // Decoding (docs/audit_model.md): greedy, at most 340 new tokens, fixed seed.
  double temperature = 0;
  int max_tokens = 340;
  int64_t seed = 0;
  // Optional structured output: a JSON schema (text); "" = none. Sent as
  // {"type": "json_schema", "json_schema": {"name": schema_name, "schema": <schema>}}.
  std::string json_schema;
  std::string schema_name = "visa_audit";

  // The most bytes of an answer's body read (any HTTP status). Past it the transfer is stopped
  // and nothing more is buffered: a 200 answer is then `oversized` (below; not retried: greedy
  // decoding answers the same again), an error page is classified by its status as usual. A
  // 340-token answer is ~2 KB.
  int64_t max_response_bytes = 64 << 10;

  // Per attempt.
  int connect_timeout_ms = 5000;
  int request_timeout_ms = 120000;  // total, connect included

  // Retries: attempt k (k >= 2) waits min(backoff_max_ms, backoff_initial_ms * 2^(k-2)) times a
  // random factor in [0.5, 1], or the server's Retry-After (capped at max_retry_after_ms) when
  // that is longer.
  int max_attempts = 5;
  int backoff_initial_ms = 250;
  int backoff_max_ms = 20000;
  int max_retry_after_ms = 120000;

  // Circuit breaker.
  int breaker_failure_threshold = 5;  // consecutive retryable failures that open it
  int breaker_open_ms = 1000;         // first cool-down; doubles on each re-open
  int breaker_max_open_ms = 60000;
  int probe_timeout_ms = 5000;  // of each GET /models probe

  // A request waiting for a free, healthy endpoint longer than this fails UNAVAILABLE.
  int queue_timeout_ms = 600000;

  // GET /models at Create must list `model` (turn off only in tests of the breaker).
  bool check_models_at_start = true;
  // An endpoint that cannot be reached at Create (connection refused, timeout, 5xx) starts
  // with its circuit breaker open and is probed like any other, instead of failing Create; one
  // that answers without the model, or refuses the key, still fails it. With every endpoint
  // unreachable the client starts with no capacity (AnyEndpointHealthy() false).
  bool open_unreachable_at_start = false;

  // Seed of the backoff jitter (0 = from the clock).
  uint64_t jitter_seed = 0;

  // Receives warnings (breaker opened/closed, retries exhausted). Called on the event-loop
  // thread; never receives the API key. nullptr = silent.
  std::function<void(std::string_view line)> log;
};

// One crop to audit. The ground-truth class is deliberately not part of it (a blind audit).
struct VlmRequest {
  std::string key;     // the audit key, echoed in the result (not sent to the endpoint)
  std::string jpeg;    // the crop's JPEG or PNG bytes (non-empty; sent with its media type)
  std::string prompt;  // the prompt text (non-empty), e.g. from core/prompt.h
};

struct VlmResult {
  std::string key;
  // OK when the endpoint answered 200 with a readable completion. Otherwise the failure:
  //   INVALID_ARGUMENT (400, 422), NOT_FOUND (404), UNAUTHENTICATED (401), PERMISSION_DENIED
  //   (403), FAILED_PRECONDITION (other permanent)    -> permanent == true
  //   UNAVAILABLE (5xx, connection errors, no healthy endpoint), RESOURCE_EXHAUSTED (429),
  //   DEADLINE_EXCEEDED (timeouts) after max_attempts -> permanent == false
  //   CANCELLED (shutdown)                              -> permanent == false
  //   RESOURCE_EXHAUSTED with oversized (200 answer over max_response_bytes) -> permanent
  // The message names the endpoint, the HTTP status and the server's own message.
  Status status;
  bool permanent = false;      // retrying the same request will not help
  std::string server_message;  // the error body's "message", verbatim ("" when none)

  // A 200 answer longer than max_response_bytes: status RESOURCE_EXHAUSTED saying so,
  // permanent, and `content` holds the first 4 KiB of the body (not parsed).
  bool oversized = false;

  std::string content;        // choices[0].message.content (the model's raw text)
  std::string finish_reason;  // "stop", "length", ...
  std::string model;          // as the endpoint reports it
  int prompt_tokens = 0;
  int completion_tokens = 0;

  int attempts = 0;       // HTTP attempts made (0 when never sent)
  double latency_ms = 0;  // of the last attempt
  double total_ms = 0;    // from Submit to done, backoff and queueing included
  std::string endpoint;   // base URL of the last attempt (credentials removed); "" if none
  int http_status = 0;    // of the last attempt; 0 when no HTTP answer (timeout, drop)
};

// Figures of one endpoint, for progress reports.
struct EndpointStats {
  std::string base_url;  // credentials removed
  int max_in_flight = 0;
  int in_flight = 0;
  int64_t succeeded = 0;        // attempts answered 200
  int64_t failed_attempts = 0;  // attempts that failed (any reason)
  int64_t retried = 0;          // failed attempts that were retried (here or elsewhere)
  int64_t permanent_failures = 0;
  double mean_latency_ms = 0;  // of successful attempts
  double p50_latency_ms = 0;   // of the last 1024 successful attempts
  double p95_latency_ms = 0;
  BreakerState breaker = BreakerState::kClosed;
  int consecutive_failures = 0;
  int64_t breaker_opens = 0;
  std::string last_error;  // "" when none yet
};

// Totals over the client's life.
struct ClientStats {
  int64_t submitted = 0;
  int64_t succeeded = 0;
  int64_t failed_permanent = 0;
  int64_t failed_retryable = 0;  // gave up after max_attempts / queue timeout
  int64_t cancelled = 0;
  int outstanding = 0;  // submitted, done not yet called
  std::vector<EndpointStats> endpoints;
};

class VlmClient {
 public:
  // Validates the options, reads the API key, checks GET /models of every endpoint (when
  // check_models_at_start) and starts the event-loop thread. Errors: INVALID_ARGUMENT (bad
  // option, unreadable key source), UNAVAILABLE (endpoint unreachable), FAILED_PRECONDITION
  // (the model is not served; the message lists what is).
  static StatusOr<std::unique_ptr<VlmClient>> Create(VlmClientOptions options);

  VlmClient(const VlmClient&) = delete;
  VlmClient& operator=(const VlmClient&) = delete;
  // Shutdown(0) when not yet shut down: in-flight requests are cancelled.
  ~VlmClient();

  using DoneCallback = std::function<void(VlmResult)>;

  // Queues `request`; `done` is then called exactly once, on the event-loop thread, with the
  // result. The request body is built here, on the caller's thread. Never blocks on the
  // network: requests beyond the free capacity wait in the client's queue (see FreeCapacity).
  // Errors (then `done` is never called): INVALID_ARGUMENT (empty jpeg or prompt),
  // FAILED_PRECONDITION (Shutdown has begun).
  Status Submit(VlmRequest request, DoneCallback done);

  // Blocking convenience: Submit and wait for the result. Not from a done callback.
  VlmResult Call(VlmRequest request);

  // How many more requests can be submitted now without waiting in the client's queue: the sum
  // of max_in_flight of endpoints whose breaker is not open, minus the requests outstanding
  // (queued, in flight or waiting to retry). Never negative. A worker loop leases this many.
  int FreeCapacity() const;
  // Whether some endpoint's breaker lets work through (false: none answers; probes go on).
  bool AnyEndpointHealthy() const;
  // Requests submitted whose done has not been called yet.
  int Outstanding() const;

  ClientStats Stats() const;

  // Stops: new Submits fail; queued requests and those waiting to retry are cancelled at once
  // (CANCELLED, never sent again); requests in flight may finish until `deadline` passes and
  // are then cancelled. Returns when every done has been called and the thread has ended.
  // Idempotent; safe from any thread except a done callback.
  void Shutdown(std::chrono::milliseconds deadline);

 private:
  class Loop;
  explicit VlmClient(std::unique_ptr<Loop> loop);
  std::unique_ptr<Loop> loop_;
};

}  // namespace visa::vlm

#endif  // VISA_VLM_VLM_CLIENT_H_

// The OpenAI-compatible VLM simulator's HTTP side (cpp-httplib, loopback by default):
//   POST /v1/chat/completions  decodes the data-URL JPEG or PNG, judges its pixels
//   (vlm_sim_judge.h),
//                              injects faults (vlm_sim_faults.h), answers like vLLM
//   GET  /v1/models            {"object":"list","data":[{"id": <model>}]}
//   GET  /health               200
// It never receives a label: only the image and the prompt reach it, and it ignores the prompt.
// With hash_answers (`--answer-mode hash`) it does not decode the image either: the answer is
// drawn from the image bytes' hash (HashedAnswer), so that a benchmark measures its clients and
// not the simulator's JPEG decoding; any bytes are accepted as the image then.
//
// A concurrency limit (max_concurrency) either queues requests beyond it (as vLLM does) or
// answers 503 (as vLLM with admission control does). With an API key, /v1 routes need
// "Authorization: Bearer <key>" (401 otherwise); the key is never logged.
//
// Request log (JSONL, one line per request, flushed at once), fields:
//   t_ms (unix ms at arrival), path, status, outcome ("ok", a fault name, "overload_503",
//   "bad_request", "unauthorized", "unknown_model"), image_hash (Hex64(Fnv1a64(decoded image))),
//   image_type (the data URL's media type: "image/jpeg", "image/png"),
//   occurrence (arrivals of this image before), in_flight (chat requests in the simulator at
//   arrival, this one included), injected_latency_ms, handle_ms, auth ("none", "ok", "missing",
//   "wrong"), remote_port, model, temperature, max_tokens, seed, response_format (bool),
//   class (the answered class, "" when none), finish_reason.
//
// Thread safety: Bind, then Serve on one thread; Stop from any thread.
#ifndef VISA_SIM_VLM_SIM_SERVER_H_
#define VISA_SIM_VLM_SIM_SERVER_H_

#include <cstdint>
#include <memory>
#include <string>

#include "core/status.h"
#include "sim/vlm_sim_faults.h"

namespace visa::sim {

struct SimOptions {
  std::string host = "127.0.0.1";
  int port = 0;  // 0 = any free port
  uint64_t seed = 0;
  std::string log_path;  // "" = no request log
  std::string model = "Qwen/Qwen3-VL-8B-Instruct";
  std::string api_key;  // "" = no authorization required
  FaultConfig faults;
  int stall_ms = 30000;
  int64_t oversized_bytes = int64_t{256} << 20;  // content of an oversized answer
  int retry_after_s = 1;
  int max_concurrency = 0;       // 0 = unlimited
  bool reject_overload = false;  // beyond max_concurrency: 503 instead of queueing
  int threads = 256;             // connection threads (one per open connection)
  bool old_error_shape = false;  // flat {"object":"error",...} instead of {"error":{...}}
  bool hash_answers = false;     // answer from the image's hash, without decoding it
};

class VlmSimulator {
 public:
  explicit VlmSimulator(SimOptions options);
  ~VlmSimulator();
  VlmSimulator(const VlmSimulator&) = delete;
  VlmSimulator& operator=(const VlmSimulator&) = delete;

  // Opens the log and binds; returns the port. INVALID_ARGUMENT / UNAVAILABLE with the reason.
  StatusOr<int> Bind();
  // Serves until Stop(). Returns when the listener has closed.
  void Serve();
  // Wakes stalled and queued requests and stops listening; flushes the log.
  void Stop();

 private:
  class Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace visa::sim

#endif  // VISA_SIM_VLM_SIM_SERVER_H_

// What libcurl itself does on this machine with the VLM client's traffic, the client taken
// away (no retries, circuit breakers, statistics, queueing or answer parsing), so that
// bench/generation_floor can print it beside the generation figures: the given request bodies
// POSTed to {base_url}/chat/completions through libcurl's event API (CurlEvents: epoll and
// curl_multi_socket_action), `inflight` at once, each answer read and dropped.
//
//   StatusOr<HttpFloorTiming> t = MeasureHttpFloor("http://127.0.0.1:8000/v1", 6000, 64,
//       [&](int i) { return BuildChatBody(params, jpegs[i % n], prompt); });
//
// The body callback runs inside the timed part (building a body is part of sending it).
// Errors: INTERNAL when libcurl cannot be set up; UNAVAILABLE naming how many requests did not
// come back 200. Not part of the client (its own target, visa::vlm_floor, linked by benchmarks
// only). Thread safety: one call at a time per thread; blocks until every request is answered.
#ifndef VISA_VLM_HTTP_FLOOR_H_
#define VISA_VLM_HTTP_FLOOR_H_

#include <functional>
#include <string>

#include "core/status.h"

namespace visa::vlm {

struct HttpFloorTiming {
  double wall_seconds = 0;
  double cpu_seconds = 0;  // this process's CPU over the same part
};

StatusOr<HttpFloorTiming> MeasureHttpFloor(const std::string& base_url, int requests, int inflight,
                                           const std::function<std::string(int)>& body_of);

}  // namespace visa::vlm

#endif  // VISA_VLM_HTTP_FLOOR_H_

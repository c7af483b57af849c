// The live figures of the audit workers (audit/work_control.h), as a progress report carries
// them beside the bank's counts: the recent rate, the ETA, paused / draining, a refused bank
// write, and each VLM endpoint's figures. Plain values, no wire type: the gRPC service turns
// them into visa.v1.Progress (proto_convert/progress_convert.h).
//
//   WorkProgress w = work->Progress(pending + leased);
//   if (!w.storage_error.empty()) ...   // the bank refuses writes; answers_held are kept
//
// Thread safety: plain values.
#ifndef VISA_CORE_WORK_PROGRESS_H_
#define VISA_CORE_WORK_PROGRESS_H_

#include <cstdint>
#include <string>
#include <vector>

namespace visa {

// One VLM endpoint, since the workers started.
struct EndpointProgress {
  std::string base_url;
  int32_t in_flight = 0;
  int32_t max_in_flight = 0;
  int64_t requests = 0;  // successes + failures
  int64_t successes = 0;
  int64_t failures = 0;  // failed attempts
  int64_t retries = 0;
  double mean_latency_ms = 0;
  bool healthy = true;     // false while its circuit breaker holds it out
  std::string last_error;  // why it is held out ("" while healthy)
};

struct WorkProgress {
  double rate_per_s = 0;  // audits committed per second, recent
  double eta_s = -1;      // 0 when nothing remains; -1 when unknown (no rate yet)
  bool paused = false;
  bool draining = false;
  // Why the bank refuses the workers' writes ("" while they succeed); answers_held are the
  // answers kept in memory meanwhile.
  std::string storage_error;
  int64_t answers_held = 0;
  std::vector<EndpointProgress> endpoints;
};

}  // namespace visa

#endif  // VISA_CORE_WORK_PROGRESS_H_

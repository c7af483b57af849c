#include "proto_convert/progress_convert.h"

namespace visa::proto_convert {

void ToProto(const WorkProgress& in, v1::Progress* out) {
  out->set_rate_per_s(in.rate_per_s);
  out->set_eta_s(in.eta_s);
  out->set_paused(in.paused);
  out->set_draining(in.draining);
  out->set_storage_error(in.storage_error);
  out->set_answers_held(in.answers_held);
  for (const EndpointProgress& e : in.endpoints) {
    v1::EndpointFigures* f = out->add_endpoints();
    f->set_base_url(e.base_url);
    f->set_in_flight(e.in_flight);
    f->set_max_in_flight(e.max_in_flight);
    f->set_requests(e.requests);
    f->set_successes(e.successes);
    f->set_failures(e.failures);
    f->set_retries(e.retries);
    f->set_mean_latency_ms(e.mean_latency_ms);
    f->set_healthy(e.healthy);
    f->set_last_error(e.last_error);
  }
}

}  // namespace visa::proto_convert

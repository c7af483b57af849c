#include "vlm/endpoint_pool.h"

#include <algorithm>
#include <utility>

#include "vlm/api_key.h"
#include "vlm/chat_json.h"

namespace visa::vlm {

EndpointPool::EndpointPool(const VlmClientOptions& options, curl_slist* headers, StatsBook* stats,
                           const ClientLog* log)
    : options_(options), headers_(headers), stats_(stats), log_(log) {
  int total = 0;
  for (const EndpointOptions& eo : options_.endpoints) {
    auto ep = std::make_unique<Endpoint>();
    ep->base = StripSlash(eo.base_url);
    ep->display = RedactUrl(ep->base);
    ep->chat_url = ep->base + "/chat/completions";
    ep->models_url = ep->base + "/models";
    ep->limit = eo.max_in_flight;
    ep->breaker = CircuitBreaker(options_.breaker_failure_threshold, options_.breaker_open_ms,
                                 options_.breaker_max_open_ms);
    total += ep->limit;
    stats_->AddEndpoint(ep->display, ep->limit);
    endpoints_.push_back(std::move(ep));
  }
  capacity_ = total;
}

Status EndpointPool::CheckModels(bool open_unreachable) {
  for (int i = 0; i < size(); ++i) {
    Endpoint* ep = &at(i);
    std::vector<std::string> ids;
    Status got = FetchModels(ep->models_url, ep->display, headers_, options_.connect_timeout_ms,
                             std::max(options_.probe_timeout_ms, 1000), &ids);
    if (!got.ok() && open_unreachable && got.code() == StatusCode::kUnavailable) {
      ep->breaker.ForceOpen(Clock::now());
      SetBreakerFigures(i);
      const std::string why = log_->Redact(got.message());
      stats_->SetLastError(static_cast<size_t>(i), why);
      log_->Log("vlm: endpoint " + ep->display + ": unreachable at start (" + why +
                "); circuit breaker open, probing GET /models until it answers");
      continue;
    }
    VISA_RETURN_IF_ERROR(got);
    if (std::find(ids.begin(), ids.end(), options_.model) == ids.end()) {
      return Status::FailedPrecondition(
          "VLM endpoint " + ep->display + " does not serve model '" + options_.model +
          "'; it serves: " + (ids.empty() ? std::string("nothing") : JoinNames(ids)));
    }
  }
  UpdateCapacity();
  return Status::Ok();
}

void EndpointPool::UpdateCapacity() {
  int total = 0;
  for (const auto& ep : endpoints_) {
    if (ep->breaker.AllowsWork()) total += ep->limit;
  }
  capacity_ = total;
}

int EndpointPool::Pick() {
  int best = -1;
  const int n = size();
  for (int k = 0; k < n; ++k) {
    const int i = (rotate_ + k) % n;
    const Endpoint& ep = at(i);
    if (!ep.breaker.AllowsWork() || ep.in_flight >= ep.limit) continue;
    if (best < 0 || ep.in_flight < at(best).in_flight) best = i;
  }
  if (best >= 0) rotate_ = (best + 1) % n;
  return best;
}

Clock::time_point EndpointPool::NextCoolDownEnd(Clock::time_point next) const {
  for (const auto& ep : endpoints_) {
    if (ep->breaker.state() == BreakerState::kOpen) {
      next = std::min(next, ep->breaker.open_until());
    }
  }
  return next;
}

void EndpointPool::StartProbes(Clock::time_point now, CURLM* multi, EasyPool* easy) {
  for (int i = 0; i < size(); ++i) {
    Endpoint& ep = at(i);
    if (!ep.breaker.ProbeDue(now)) continue;
    ep.breaker.OnProbeStarted();
    CURL* e = easy->Take();
    ep.probe = e;
    ep.probe_body.Reset(kMaxModelsBytes);
    SetCommonOptions(e, ep.models_url, headers_, options_.connect_timeout_ms, ep.probe_errbuf);
    curl_easy_setopt(e, CURLOPT_WRITEDATA, &ep.probe_body);
    curl_easy_setopt(e, CURLOPT_TIMEOUT_MS, static_cast<long>(options_.probe_timeout_ms));
    curl_multi_add_handle(multi, e);
    SetBreakerFigures(i);
  }
}

int EndpointPool::TakeProbe(CURL* easy) {
  for (int i = 0; i < size(); ++i) {
    if (at(i).probe == easy) {
      at(i).probe = nullptr;
      return i;
    }
  }
  return -1;
}

void EndpointPool::OnProbeDone(int i, CURLcode rc, int http, Clock::time_point now) {
  Endpoint& ep = at(i);
  std::string why;
  if (ep.probe_body.over) {
    why = "answered more than " + std::to_string(kMaxModelsBytes) + " bytes";
  } else if (rc != CURLE_OK) {
    why = ep.probe_errbuf[0] != 0 ? ep.probe_errbuf : curl_easy_strerror(rc);
  } else if (http != 200) {
    why = "HTTP " + std::to_string(http) + ": " + ServerMessage(ep.probe_body.data);
  } else {
    StatusOr<std::vector<std::string>> ids = ParseModelList(ep.probe_body.data);
    if (!ids.ok()) {
      why = ids.status().message();
    } else if (std::find(ids->begin(), ids->end(), options_.model) == ids->end()) {
      why = "model '" + options_.model + "' not served; it serves: " + JoinNames(*ids);
    }
  }
  ep.breaker.OnProbeResult(why.empty(), now);
  SetBreakerFigures(i);
  UpdateCapacity();
  if (why.empty()) {
    log_->Log("vlm: endpoint " + ep.display + ": probe GET /models ok; back on trial");
  } else {
    log_->Log("vlm: endpoint " + ep.display + ": probe GET /models failed: " + log_->Redact(why));
  }
}

void EndpointPool::CancelProbes(CURLM* multi, EasyPool* easy) {
  for (auto& ep : endpoints_) {
    if (ep->probe == nullptr) continue;
    curl_multi_remove_handle(multi, ep->probe);
    easy->Give(ep->probe);
    ep->probe = nullptr;
  }
}

void EndpointPool::SetBreakerFigures(int i) {
  stats_->SetBreaker(static_cast<size_t>(i), at(i).breaker);
}

}  // namespace visa::vlm

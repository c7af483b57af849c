#include "vlm/vlm_client.h"

#include <curl/curl.h>

#include <algorithm>
#include <atomic>
#include <cctype>
#include <ctime>
#include <deque>
#include <future>
#include <mutex>
#include <queue>
#include <thread>
#include <unordered_map>
#include <utility>

#include "core/utf8.h"
#include "vlm/api_key.h"
#include "vlm/chat_json.h"
#include "vlm/retry_policy.h"

namespace visa::vlm {
namespace {

using Clock = std::chrono::steady_clock;

double MsBetween(Clock::time_point a, Clock::time_point b) {
  return std::chrono::duration<double, std::milli>(b - a).count();
}

// A response body, read up to `limit` bytes: past it the write callback keeps the first
// `limit` bytes, sets `over` and stops the transfer (libcurl ends it with CURLE_WRITE_ERROR),
// so nothing larger is ever buffered.
struct BodySink {
  std::string data;
  size_t limit = 0;
  bool over = false;
  void Reset(size_t max_bytes) {
    data.clear();
    limit = max_bytes;
    over = false;
  }
};

size_t AppendBody(char* data, size_t size, size_t n, void* out) {
  auto* sink = static_cast<BodySink*>(out);
  const size_t len = size * n;
  if (len > sink->limit - sink->data.size()) {
    sink->data.append(data, sink->limit - sink->data.size());
    sink->over = true;
    return 0;
  }
  sink->data.append(data, len);
  return len;
}

// A GET /models answer is a short list; a longer one is not read.
constexpr size_t kMaxModelsBytes = 1 << 20;
// What an oversized answer keeps of its body (VlmResult::content).
constexpr size_t kOversizedPrefixBytes = 4096;

// Keeps the value of a Retry-After header of the current answer.
size_t ReadHeader(char* data, size_t size, size_t n, void* out) {
  std::string_view line(data, size * n);
  constexpr std::string_view kName = "retry-after:";
  if (line.size() > kName.size()) {
    bool match = true;
    for (size_t i = 0; i < kName.size() && match; ++i) {
      match = std::tolower(static_cast<unsigned char>(line[i])) == kName[i];
    }
    if (match) *static_cast<std::string*>(out) = std::string(line.substr(kName.size()));
  }
  return size * n;
}

std::string StripSlash(std::string url) {
  while (!url.empty() && url.back() == '/') url.pop_back();
  return url;
}

// The server's message of a failed answer: the error object's message, else the start of the
// body (a proxy's HTML page, a plain-text 503).
std::string ServerMessage(const std::string& body) {
  std::string m = ErrorMessageOf(body);
  if (!m.empty()) return m;
  std::string s = body.substr(0, 200);
  for (char& c : s) {
    if (c == '\n' || c == '\r') c = ' ';
  }
  return s;
}

// One submitted request and its current attempt.
struct Job {
  std::string key;
  std::string body;
  VlmClient::DoneCallback done;
  Clock::time_point submitted;
  Clock::time_point queued_at;
  Clock::time_point attempt_start;
  int attempts = 0;
  int endpoint = -1;  // of the current or last attempt
  CURL* easy = nullptr;
  BodySink response;
  std::string retry_after;
  char errbuf[CURL_ERROR_SIZE] = {};
  VlmResult result;  // the last attempt's outcome so far
};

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

// The figures Stats() reports for one endpoint, kept under the stats mutex.
struct Figures {
  EndpointStats s;
  double latency_sum = 0;
  std::vector<double> ring;  // last successful latencies
  size_t ring_next = 0;
};

constexpr size_t kLatencyRing = 1024;

double Percentile(std::vector<double> v, double p) {
  if (v.empty()) return 0;
  size_t k = static_cast<size_t>(p * static_cast<double>(v.size() - 1) + 0.5);
  std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(k), v.end());
  return v[k];
}

// GET {base}/models synchronously (at Create). Fills *ids or returns why not.
Status FetchModels(const std::string& models_url, const std::string& display, curl_slist* headers,
                   int connect_timeout_ms, int timeout_ms, std::vector<std::string>* ids) {
  CURL* e = curl_easy_init();
  if (e == nullptr) return Status::Internal("curl_easy_init failed");
  BodySink sink;
  sink.Reset(kMaxModelsBytes);
  const std::string& body = sink.data;
  char errbuf[CURL_ERROR_SIZE] = {};
  curl_easy_setopt(e, CURLOPT_URL, models_url.c_str());
  curl_easy_setopt(e, CURLOPT_HTTPHEADER, headers);
  curl_easy_setopt(e, CURLOPT_WRITEFUNCTION, AppendBody);
  curl_easy_setopt(e, CURLOPT_WRITEDATA, &sink);
  curl_easy_setopt(e, CURLOPT_CONNECTTIMEOUT_MS, static_cast<long>(connect_timeout_ms));
  curl_easy_setopt(e, CURLOPT_TIMEOUT_MS, static_cast<long>(timeout_ms));
  curl_easy_setopt(e, CURLOPT_NOSIGNAL, 1L);
  curl_easy_setopt(e, CURLOPT_ERRORBUFFER, errbuf);
  CURLcode rc = curl_easy_perform(e);
  long http = 0;
  curl_easy_getinfo(e, CURLINFO_RESPONSE_CODE, &http);
  curl_easy_cleanup(e);
  const std::string where = "VLM endpoint " + display + ": GET /models";
  if (sink.over) {
    return Status::FailedPrecondition(where + " answered more than " +
                                      std::to_string(kMaxModelsBytes) + " bytes");
  }
  if (rc != CURLE_OK) {
    return Status::Unavailable(where +
                               " failed: " + (errbuf[0] != 0 ? errbuf : curl_easy_strerror(rc)));
  }
  if (http != 200) {
    FailureClass f = ClassifyHttpStatus(static_cast<int>(http));
    std::string hint = http == 401 || http == 403 ? " (check the API key)" : "";
    // An OpenAI-compatible server serves its API under /v1: a base URL without it 404s here.
    const bool ends_in_v1 =
        display.size() >= 3 && display.compare(display.size() - 3, 3, "/v1") == 0;
    if (http == 404 && !ends_in_v1) {
      hint = " (does the URL end in /v1? e.g. http://host:8000/v1)";
    } else if (http == 404) {
      hint = " (no /models there: is this an OpenAI-compatible server?)";
    }
    return Status(
        f.retryable ? StatusCode::kUnavailable : f.code,
        where + " answered HTTP " + std::to_string(http) + hint + ": " + ServerMessage(body));
  }
  StatusOr<std::vector<std::string>> list = ParseModelList(body);
  if (!list.ok()) return list.status().WithContext(where);
  *ids = std::move(*list);
  return Status::Ok();
}

}  // namespace

class VlmClient::Loop {
 public:
  Loop(VlmClientOptions options, std::string api_key, ChatParams params)
      : options_(std::move(options)),
        api_key_(std::move(api_key)),
        params_(std::move(params)),
        backoff_(options_.backoff_initial_ms, options_.backoff_max_ms,
                 options_.jitter_seed != 0
                     ? options_.jitter_seed
                     : static_cast<uint64_t>(Clock::now().time_since_epoch().count())) {
    headers_ = curl_slist_append(headers_, "Content-Type: application/json");
    headers_ = curl_slist_append(headers_, "Expect:");
    if (!api_key_.empty()) {
      headers_ = curl_slist_append(headers_, ("Authorization: Bearer " + api_key_).c_str());
    }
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
      Figures f;
      f.s.base_url = ep->display;
      f.s.max_in_flight = ep->limit;
      figures_.push_back(std::move(f));
      endpoints_.push_back(std::move(ep));
    }
    capacity_ = total;
  }

  ~Loop() {
    for (CURL* e : free_easy_) curl_easy_cleanup(e);
    if (multi_ != nullptr) curl_multi_cleanup(multi_);
    curl_slist_free_all(headers_);
  }

  // Checks every endpoint's model list (blocking). With open_unreachable, an endpoint that
  // cannot be reached starts with its breaker open (probed by the loop) instead of failing.
  Status CheckModels(bool open_unreachable) {
    for (size_t i = 0; i < endpoints_.size(); ++i) {
      Endpoint* ep = endpoints_[i].get();
      std::vector<std::string> ids;
      Status got = FetchModels(ep->models_url, ep->display, headers_, options_.connect_timeout_ms,
                               std::max(options_.probe_timeout_ms, 1000), &ids);
      if (!got.ok() && open_unreachable && got.code() == StatusCode::kUnavailable) {
        ep->breaker.ForceOpen(Clock::now());
        SetBreakerFigures(i);
        const std::string why = Redact(got.message());
        {
          std::lock_guard<std::mutex> lock(stats_mu_);
          figures_[i].s.last_error = why;
        }
        Log("vlm: endpoint " + ep->display + ": unreachable at start (" + why +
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

  Status Start() {
    multi_ = curl_multi_init();
    if (multi_ == nullptr) return Status::Internal("curl_multi_init failed");
    long max_conn = capacity_.load() + static_cast<long>(endpoints_.size()) + 8;
    curl_multi_setopt(multi_, CURLMOPT_MAXCONNECTS, max_conn);
    thread_ = std::thread([this] { Run(); });
    return Status::Ok();
  }

  Status Submit(VlmRequest request, DoneCallback done) {
    if (request.jpeg.empty()) return Status::InvalidArgument("VLM request: jpeg is empty");
    if (request.prompt.empty()) return Status::InvalidArgument("VLM request: prompt is empty");
    if (!done) return Status::InvalidArgument("VLM request: no done callback");
    auto call = std::make_unique<Job>();
    call->key = std::move(request.key);
    call->body = BuildChatBody(params_, request.jpeg, request.prompt);
    call->done = std::move(done);
    call->submitted = Clock::now();
    {
      std::lock_guard<std::mutex> lock(mu_);
      if (stopping_) return Status::FailedPrecondition("VLM client is shutting down");
      inbox_.push_back(std::move(call));
      ++outstanding_;
      submitted_total_.fetch_add(1, std::memory_order_relaxed);
    }
    curl_multi_wakeup(multi_);
    return Status::Ok();
  }

  int FreeCapacity() const { return std::max(0, capacity_.load() - outstanding_.load()); }
  bool AnyEndpointHealthy() const { return capacity_.load() > 0; }
  int Outstanding() const { return outstanding_.load(); }

  ClientStats Stats() const {
    ClientStats out;
    std::lock_guard<std::mutex> lock(stats_mu_);
    out = totals_;
    out.submitted = submitted_total_.load();
    out.outstanding = outstanding_.load();
    for (const Figures& f : figures_) {
      EndpointStats s = f.s;
      s.mean_latency_ms = s.succeeded > 0 ? f.latency_sum / static_cast<double>(s.succeeded) : 0;
      s.p50_latency_ms = Percentile(f.ring, 0.5);
      s.p95_latency_ms = Percentile(f.ring, 0.95);
      out.endpoints.push_back(std::move(s));
    }
    return out;
  }

  void Shutdown(std::chrono::milliseconds deadline) {
    {
      std::lock_guard<std::mutex> lock(mu_);
      if (!stopping_) {
        stopping_ = true;
        stop_deadline_ = Clock::now() + deadline;
      }
    }
    if (multi_ != nullptr) curl_multi_wakeup(multi_);
    std::lock_guard<std::mutex> join_lock(join_mu_);
    if (thread_.joinable()) thread_.join();
  }

 private:
  void Log(const std::string& line) {
    if (options_.log) options_.log(Redact(line));
  }

  // Removes the API key from text that came from elsewhere (a server echoing it back).
  std::string Redact(std::string s) const {
    if (api_key_.empty()) return s;
    for (size_t p = s.find(api_key_); p != std::string::npos; p = s.find(api_key_, p)) {
      s.replace(p, api_key_.size(), "<redacted>");
    }
    return s;
  }

  void Run() {
    while (true) {
      int running = 0;
      curl_multi_perform(multi_, &running);
      HandleFinished();
      const Clock::time_point now = Clock::now();
      const bool stopping = TakeInbox();
      if (stopping) {
        CancelWaiting();
        CancelProbes();
        if (now >= stop_deadline_) CancelInFlight(now);
        if (calls_.empty()) break;
      } else {
        FireRetries(now);
        ExpireQueued(now);
        StartProbes(now);
        Dispatch(now);
      }
      curl_multi_poll(multi_, nullptr, 0, PollTimeoutMs(now, stopping), nullptr);
    }
  }

  // Moves submitted calls into the queue; returns whether Shutdown has begun.
  bool TakeInbox() {
    std::vector<std::unique_ptr<Job>> in;
    bool stopping;
    {
      std::lock_guard<std::mutex> lock(mu_);
      in.swap(inbox_);
      stopping = stopping_;
    }
    const Clock::time_point now = Clock::now();
    for (auto& c : in) {
      c->queued_at = now;
      pending_.push_back(c.get());
      calls_.emplace(c.get(), std::move(c));
    }
    return stopping;
  }

  int PollTimeoutMs(Clock::time_point now, bool stopping) const {
    Clock::time_point next = now + std::chrono::milliseconds(1000);
    if (stopping) next = std::min(next, stop_deadline_);
    if (!retries_.empty()) next = std::min(next, retries_.top().first);
    if (!pending_.empty()) next = std::min(next, now + std::chrono::milliseconds(100));
    for (const auto& ep : endpoints_) {
      if (ep->breaker.state() == BreakerState::kOpen) {
        next = std::min(next, ep->breaker.open_until());
      }
    }
    auto ms = std::chrono::duration_cast<std::chrono::milliseconds>(next - now).count();
    return static_cast<int>(std::clamp<int64_t>(ms + 1, 0, 1000));
  }

  int PickEndpoint() {
    int best = -1;
    const int n = static_cast<int>(endpoints_.size());
    for (int k = 0; k < n; ++k) {
      const int i = (rotate_ + k) % n;
      const Endpoint& ep = *endpoints_[i];
      if (!ep.breaker.AllowsWork() || ep.in_flight >= ep.limit) continue;
      if (best < 0 || ep.in_flight < endpoints_[best]->in_flight) best = i;
    }
    if (best >= 0) rotate_ = (best + 1) % n;
    return best;
  }

  void Dispatch(Clock::time_point now) {
    while (!pending_.empty()) {
      const int e = PickEndpoint();
      if (e < 0) return;
      Job* c = pending_.front();
      pending_.pop_front();
      StartAttempt(c, e, now);
    }
  }

  CURL* TakeEasy() {
    if (free_easy_.empty()) return curl_easy_init();
    CURL* e = free_easy_.back();
    free_easy_.pop_back();
    curl_easy_reset(e);
    return e;
  }

  void SetCommon(CURL* e, const std::string& url, char* errbuf) {
    curl_easy_setopt(e, CURLOPT_URL, url.c_str());
    curl_easy_setopt(e, CURLOPT_HTTPHEADER, headers_);
    curl_easy_setopt(e, CURLOPT_WRITEFUNCTION, AppendBody);
    curl_easy_setopt(e, CURLOPT_CONNECTTIMEOUT_MS, static_cast<long>(options_.connect_timeout_ms));
    curl_easy_setopt(e, CURLOPT_NOSIGNAL, 1L);
    curl_easy_setopt(e, CURLOPT_HTTP_VERSION, static_cast<long>(CURL_HTTP_VERSION_1_1));
    curl_easy_setopt(e, CURLOPT_TCP_KEEPALIVE, 1L);
    curl_easy_setopt(e, CURLOPT_ERRORBUFFER, errbuf);
    errbuf[0] = 0;
  }

  void StartAttempt(Job* c, int e, Clock::time_point now) {
    Endpoint& ep = *endpoints_[e];
    CURL* easy = TakeEasy();
    c->easy = easy;
    c->endpoint = e;
    c->response.Reset(static_cast<size_t>(options_.max_response_bytes));
    c->retry_after.clear();
    c->attempt_start = now;
    ++c->attempts;
    SetCommon(easy, ep.chat_url, c->errbuf);
    curl_easy_setopt(easy, CURLOPT_POST, 1L);
    curl_easy_setopt(easy, CURLOPT_POSTFIELDS, c->body.data());
    curl_easy_setopt(easy, CURLOPT_POSTFIELDSIZE_LARGE, static_cast<curl_off_t>(c->body.size()));
    curl_easy_setopt(easy, CURLOPT_WRITEDATA, &c->response);
    curl_easy_setopt(easy, CURLOPT_HEADERFUNCTION, ReadHeader);
    curl_easy_setopt(easy, CURLOPT_HEADERDATA, &c->retry_after);
    curl_easy_setopt(easy, CURLOPT_TIMEOUT_MS, static_cast<long>(options_.request_timeout_ms));
    curl_easy_setopt(easy, CURLOPT_PRIVATE, c);
    curl_multi_add_handle(multi_, easy);
    ++ep.in_flight;
    std::lock_guard<std::mutex> lock(stats_mu_);
    figures_[e].s.in_flight = ep.in_flight;
  }

  void HandleFinished() {
    int left = 0;
    while (CURLMsg* m = curl_multi_info_read(multi_, &left)) {
      if (m->msg != CURLMSG_DONE) continue;
      CURL* easy = m->easy_handle;
      const CURLcode rc = m->data.result;
      long http = 0;
      curl_easy_getinfo(easy, CURLINFO_RESPONSE_CODE, &http);
      curl_multi_remove_handle(multi_, easy);
      free_easy_.push_back(easy);
      const Clock::time_point now = Clock::now();
      bool probe = false;
      for (size_t i = 0; i < endpoints_.size(); ++i) {
        if (endpoints_[i]->probe == easy) {
          endpoints_[i]->probe = nullptr;
          OnProbeDone(static_cast<int>(i), rc, static_cast<int>(http), now);
          probe = true;
          break;
        }
      }
      if (probe) continue;
      char* priv = nullptr;
      curl_easy_getinfo(easy, CURLINFO_PRIVATE, &priv);
      OnAttemptDone(reinterpret_cast<Job*>(priv), rc, static_cast<int>(http), now);
    }
  }

  void OnAttemptDone(Job* c, CURLcode rc, int http, Clock::time_point now) {
    Endpoint& ep = *endpoints_[c->endpoint];
    Figures& fig = figures_[c->endpoint];
    --ep.in_flight;
    c->easy = nullptr;
    VlmResult& r = c->result;
    r.latency_ms = MsBetween(c->attempt_start, now);
    r.endpoint = ep.display;
    r.http_status = rc == CURLE_OK ? http : 0;
    r.server_message.clear();

    FailureClass failure;
    std::string why;
    const std::string& body = c->response.data;
    if (c->response.over && http == 200) {
      // Greedy decoding gives the same answer again: not retried, and the endpoint is alive.
      ep.breaker.OnSuccess();
      {
        std::lock_guard<std::mutex> lock(stats_mu_);
        fig.s.in_flight = ep.in_flight;
        ++fig.s.succeeded;
        fig.s.consecutive_failures = 0;
      }
      r.http_status = 200;
      r.oversized = true;
      r.permanent = true;
      int replaced = 0;  // stored as text: valid UTF-8, cut at a character
      r.content = RepairUtf8(Utf8Prefix(body, kOversizedPrefixBytes), &replaced);
      r.status = Status::ResourceExhausted(
          "answer from " + ep.display + " longer than vlm.max_response_bytes (" +
          std::to_string(options_.max_response_bytes) + " bytes); not read further");
      Finish(c, now);
      return;
    }
    if (c->response.over && http != 0) {
      rc = CURLE_OK;  // an error page cut at the limit: the status says enough
      r.http_status = http;
    }
    if (rc == CURLE_OK && http == 200) {
      StatusOr<ChatCompletion> cc = ParseChatCompletion(body);
      if (cc.ok()) {
        ep.breaker.OnSuccess();
        {
          std::lock_guard<std::mutex> lock(stats_mu_);
          fig.s.in_flight = ep.in_flight;
          ++fig.s.succeeded;
          fig.s.consecutive_failures = 0;
          fig.latency_sum += r.latency_ms;
          if (fig.ring.size() < kLatencyRing) {
            fig.ring.push_back(r.latency_ms);
          } else {
            fig.ring[fig.ring_next] = r.latency_ms;
            fig.ring_next = (fig.ring_next + 1) % kLatencyRing;
          }
        }
        r.status = Status::Ok();
        r.permanent = false;
        r.content = std::move(cc->content);
        r.finish_reason = std::move(cc->finish_reason);
        r.model = std::move(cc->model);
        r.prompt_tokens = cc->prompt_tokens;
        r.completion_tokens = cc->completion_tokens;
        Finish(c, now);
        return;
      }
      // A 200 that is no chat completion (a proxy page, a cut body): retry elsewhere.
      failure = {StatusCode::kUnavailable, true, false};
      why = "HTTP 200 from " + ep.display +
            " without a readable completion: " + cc.status().message();
    } else if (rc != CURLE_OK) {
      failure = ClassifyTransportError(rc);
      why = std::string(rc == CURLE_OPERATION_TIMEDOUT ? "timeout" : "transport error") +
            " talking to " + ep.display + ": " +
            (c->errbuf[0] != 0 ? c->errbuf : curl_easy_strerror(rc));
    } else {
      failure = ClassifyHttpStatus(http);
      r.server_message = Redact(ServerMessage(body));
      why = "HTTP " + std::to_string(http) + " from " + ep.display + ": " + r.server_message;
    }
    why = Redact(std::move(why));

    bool opened = false;
    if (failure.counts_for_breaker) opened = ep.breaker.OnFailure(now);
    const bool retry = failure.retryable && c->attempts < options_.max_attempts && !Stopping();
    {
      std::lock_guard<std::mutex> lock(stats_mu_);
      fig.s.in_flight = ep.in_flight;
      ++fig.s.failed_attempts;
      if (retry) ++fig.s.retried;
      if (!failure.retryable) ++fig.s.permanent_failures;
      fig.s.consecutive_failures = ep.breaker.consecutive_failures();
      fig.s.breaker = ep.breaker.state();
      fig.s.breaker_opens = ep.breaker.opens();
      fig.s.last_error = why;
    }
    if (opened) {
      UpdateCapacity();
      Log("vlm: endpoint " + ep.display + ": circuit breaker open after " +
          std::to_string(ep.breaker.consecutive_failures()) +
          " consecutive failures; last: " + why);
    }
    r.permanent = !failure.retryable;
    if (retry) {
      r.status = Status(failure.code, why);
      std::optional<int64_t> asked = ParseRetryAfterMs(c->retry_after, std::time(nullptr));
      const int64_t wait = backoff_.DelayMs(c->attempts, asked, options_.max_retry_after_ms);
      retries_.emplace(now + std::chrono::milliseconds(wait), c);
      return;
    }
    if (failure.retryable && c->attempts >= options_.max_attempts) {
      why = "gave up after " + std::to_string(c->attempts) + " attempts; last: " + why;
    }
    r.status = Status(failure.code, why);
    Finish(c, now);
  }

  bool Stopping() {
    std::lock_guard<std::mutex> lock(mu_);
    return stopping_;
  }

  // Hands the result to `done` and forgets the call.
  void Finish(Job* c, Clock::time_point now) {
    auto it = calls_.find(c);
    std::unique_ptr<Job> owned = std::move(it->second);
    calls_.erase(it);
    VlmResult r = std::move(c->result);
    r.key = std::move(c->key);
    r.attempts = c->attempts;
    r.total_ms = MsBetween(c->submitted, now);
    {
      std::lock_guard<std::mutex> lock(stats_mu_);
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
    --outstanding_;
    DoneCallback done = std::move(c->done);
    owned.reset();
    done(std::move(r));
  }

  void FireRetries(Clock::time_point now) {
    while (!retries_.empty() && retries_.top().first <= now) {
      Job* c = retries_.top().second;
      retries_.pop();
      c->queued_at = now;
      pending_.push_front(c);  // retries first: they have waited already
    }
  }

  void ExpireQueued(Clock::time_point now) {
    if (now - last_expiry_scan_ < std::chrono::milliseconds(100)) return;
    last_expiry_scan_ = now;
    const auto limit = std::chrono::milliseconds(options_.queue_timeout_ms);
    std::vector<Job*> expired;
    for (auto it = pending_.begin(); it != pending_.end();) {
      if (now - (*it)->queued_at >= limit) {
        expired.push_back(*it);
        it = pending_.erase(it);
      } else {
        ++it;
      }
    }
    for (Job* c : expired) {
      std::string why = "no healthy VLM endpoint with free capacity for " +
                        std::to_string(options_.queue_timeout_ms) + " ms";
      if (!c->result.status.ok()) why += "; last: " + c->result.status.message();
      c->result.status = Status::Unavailable(why);
      c->result.permanent = false;
      Finish(c, now);
    }
  }

  void CancelWaiting() {
    const Clock::time_point now = Clock::now();
    std::vector<Job*> waiting(pending_.begin(), pending_.end());
    pending_.clear();
    while (!retries_.empty()) {
      waiting.push_back(retries_.top().second);
      retries_.pop();
    }
    for (Job* c : waiting) {
      c->result.status =
          Status::Cancelled(c->attempts == 0 ? "VLM client shut down before sending"
                                             : "VLM client shut down before retrying; last: " +
                                                   c->result.status.message());
      c->result.permanent = false;
      Finish(c, now);
    }
  }

  void CancelInFlight(Clock::time_point now) {
    std::vector<Job*> flying;
    for (auto& [c, owned] : calls_) {
      if (c->easy != nullptr) flying.push_back(c);
    }
    for (Job* c : flying) {
      curl_multi_remove_handle(multi_, c->easy);
      free_easy_.push_back(c->easy);
      c->easy = nullptr;
      Endpoint& ep = *endpoints_[c->endpoint];
      --ep.in_flight;
      {
        std::lock_guard<std::mutex> lock(stats_mu_);
        figures_[c->endpoint].s.in_flight = ep.in_flight;
      }
      c->result.endpoint = ep.display;
      c->result.http_status = 0;
      c->result.latency_ms = MsBetween(c->attempt_start, now);
      c->result.status = Status::Cancelled("VLM client shut down; request to " + ep.display +
                                           " cancelled in flight");
      c->result.permanent = false;
      Finish(c, now);
    }
  }

  void StartProbes(Clock::time_point now) {
    for (size_t i = 0; i < endpoints_.size(); ++i) {
      Endpoint& ep = *endpoints_[i];
      if (!ep.breaker.ProbeDue(now)) continue;
      ep.breaker.OnProbeStarted();
      CURL* e = TakeEasy();
      ep.probe = e;
      ep.probe_body.Reset(kMaxModelsBytes);
      SetCommon(e, ep.models_url, ep.probe_errbuf);
      curl_easy_setopt(e, CURLOPT_WRITEDATA, &ep.probe_body);
      curl_easy_setopt(e, CURLOPT_TIMEOUT_MS, static_cast<long>(options_.probe_timeout_ms));
      curl_multi_add_handle(multi_, e);
      SetBreakerFigures(i);
    }
  }

  void OnProbeDone(int i, CURLcode rc, int http, Clock::time_point now) {
    Endpoint& ep = *endpoints_[i];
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
    SetBreakerFigures(static_cast<size_t>(i));
    UpdateCapacity();
    if (why.empty()) {
      Log("vlm: endpoint " + ep.display + ": probe GET /models ok; back on trial");
    } else {
      Log("vlm: endpoint " + ep.display + ": probe GET /models failed: " + Redact(why));
    }
  }

  void CancelProbes() {
    for (size_t i = 0; i < endpoints_.size(); ++i) {
      Endpoint& ep = *endpoints_[i];
      if (ep.probe == nullptr) continue;
      curl_multi_remove_handle(multi_, ep.probe);
      free_easy_.push_back(ep.probe);
      ep.probe = nullptr;
    }
  }

  void SetBreakerFigures(size_t i) {
    std::lock_guard<std::mutex> lock(stats_mu_);
    figures_[i].s.breaker = endpoints_[i]->breaker.state();
    figures_[i].s.breaker_opens = endpoints_[i]->breaker.opens();
    figures_[i].s.consecutive_failures = endpoints_[i]->breaker.consecutive_failures();
  }

  void UpdateCapacity() {
    int total = 0;
    for (const auto& ep : endpoints_) {
      if (ep->breaker.AllowsWork()) total += ep->limit;
    }
    capacity_ = total;
  }

  const VlmClientOptions options_;
  const std::string api_key_;
  const ChatParams params_;
  curl_slist* headers_ = nullptr;  // shared by every transfer; immutable after construction
  CURLM* multi_ = nullptr;         // used by the loop thread; curl_multi_wakeup from any
  std::thread thread_;
  std::mutex join_mu_;  // serializes concurrent Shutdown calls

  // Shared with submitting threads.
  std::mutex mu_;
  std::vector<std::unique_ptr<Job>> inbox_;  // guarded by mu_
  bool stopping_ = false;                    // guarded by mu_
  Clock::time_point stop_deadline_{};        // written under mu_ before stopping_ is read
  std::atomic<int> outstanding_{0};
  std::atomic<int> capacity_{0};
  std::atomic<int64_t> submitted_total_{0};

  // Figures, read by Stats() from any thread.
  mutable std::mutex stats_mu_;
  std::vector<Figures> figures_;  // guarded by stats_mu_
  ClientStats totals_;            // guarded by stats_mu_ (counters only)

  // Event-loop thread only.
  std::vector<std::unique_ptr<Endpoint>> endpoints_;
  std::unordered_map<Job*, std::unique_ptr<Job>> calls_;
  std::deque<Job*> pending_;
  using Timed = std::pair<Clock::time_point, Job*>;
  std::priority_queue<Timed, std::vector<Timed>, std::greater<Timed>> retries_;
  std::vector<CURL*> free_easy_;
  Backoff backoff_;
  int rotate_ = 0;
  Clock::time_point last_expiry_scan_{};
};

StatusOr<std::unique_ptr<VlmClient>> VlmClient::Create(VlmClientOptions o) {
  if (o.endpoints.empty()) return Status::InvalidArgument("VLM client: no endpoint given");
  for (const EndpointOptions& e : o.endpoints) {
    if (e.base_url.rfind("http://", 0) != 0 && e.base_url.rfind("https://", 0) != 0) {
      return Status::InvalidArgument("VLM endpoint '" + RedactUrl(e.base_url) +
                                     "': base URL must start with http:// or https://");
    }
    if (e.max_in_flight < 1) {
      return Status::InvalidArgument("VLM endpoint " + RedactUrl(e.base_url) +
                                     ": max_in_flight must be >= 1");
    }
  }
  if (o.model.empty()) return Status::InvalidArgument("VLM client: model is empty");
  if (o.max_attempts < 1) return Status::InvalidArgument("VLM client: max_attempts must be >= 1");
  if (o.max_tokens < 1) return Status::InvalidArgument("VLM client: max_tokens must be >= 1");
  if (o.max_response_bytes < 1024) {
    return Status::InvalidArgument("VLM client: max_response_bytes must be >= 1024");
  }
  if (o.connect_timeout_ms < 1 || o.request_timeout_ms < 1 || o.probe_timeout_ms < 1 ||
      o.queue_timeout_ms < 1) {
    return Status::InvalidArgument("VLM client: timeouts must be >= 1 ms");
  }
  static std::once_flag curl_init;
  std::call_once(curl_init, [] { curl_global_init(CURL_GLOBAL_DEFAULT); });

  StatusOr<std::string> key = LoadApiKey(o.api_key_env, o.api_key_file);
  if (!key.ok()) return key.status();
  ChatParams params;
  params.model = o.model;
  params.temperature = o.temperature;
  params.max_tokens = o.max_tokens;
  params.seed = o.seed;
  params.schema_name = o.schema_name;
  if (!o.json_schema.empty()) {
    params.json_schema = nlohmann::json::parse(o.json_schema, nullptr, false);
    if (params.json_schema.is_discarded() || !params.json_schema.is_object()) {
      return Status::InvalidArgument("VLM client: json_schema is not a JSON object");
    }
  }
  const bool check = o.check_models_at_start;
  const bool open_unreachable = o.open_unreachable_at_start;
  auto loop = std::make_unique<Loop>(std::move(o), std::move(*key), std::move(params));
  if (check) VISA_RETURN_IF_ERROR(loop->CheckModels(open_unreachable));
  VISA_RETURN_IF_ERROR(loop->Start());
  return std::unique_ptr<VlmClient>(new VlmClient(std::move(loop)));
}

VlmClient::VlmClient(std::unique_ptr<Loop> loop) : loop_(std::move(loop)) {}

VlmClient::~VlmClient() { loop_->Shutdown(std::chrono::milliseconds(0)); }

Status VlmClient::Submit(VlmRequest request, DoneCallback done) {
  return loop_->Submit(std::move(request), std::move(done));
}

VlmResult VlmClient::Call(VlmRequest request) {
  std::promise<VlmResult> promise;
  std::future<VlmResult> future = promise.get_future();
  std::string key = request.key;
  Status s =
      Submit(std::move(request), [&promise](VlmResult r) { promise.set_value(std::move(r)); });
  if (!s.ok()) {
    VlmResult r;
    r.key = std::move(key);
    r.status = s;
    r.permanent = s.code() == StatusCode::kInvalidArgument;
    return r;
  }
  return future.get();
}

int VlmClient::FreeCapacity() const { return loop_->FreeCapacity(); }
bool VlmClient::AnyEndpointHealthy() const { return loop_->AnyEndpointHealthy(); }
int VlmClient::Outstanding() const { return loop_->Outstanding(); }
ClientStats VlmClient::Stats() const { return loop_->Stats(); }
void VlmClient::Shutdown(std::chrono::milliseconds deadline) { loop_->Shutdown(deadline); }

}  // namespace visa::vlm

#include "vlm/vlm_client.h"

#include <curl/curl.h>

#include <algorithm>
#include <atomic>
#include <ctime>
#include <deque>
#include <future>
#include <mutex>
#include <queue>
#include <thread>
#include <unordered_map>
#include <utility>

#include "core/mutex.h"
#include "core/utf8.h"
#include "vlm/api_key.h"
#include "vlm/chat_json.h"
#include "vlm/curl_events.h"
#include "vlm/endpoint_pool.h"
#include "vlm/retry_policy.h"
#include "vlm/transfer.h"
#include "vlm/vlm_stats.h"

namespace visa::vlm {
namespace {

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

}  // namespace

// The client's event loop and its requests (the transfers): submitted requests wait in the
// inbox (shared with submitting threads, under mu_), then in the loop's queue, in flight on
// an endpoint of the pool, or waiting to retry; the endpoints (endpoint_pool.h) and the
// figures (vlm_stats.h) are the two other parts.
class VlmClient::Loop {
 public:
  Loop(VlmClientOptions options, std::string api_key, ChatParams params)
      : options_(std::move(options)),
        api_key_(std::move(api_key)),
        params_(std::move(params)),
        log_(options_.log, api_key_),
        headers_(MakeHeaders(api_key_)),
        pool_(options_, headers_, &stats_, &log_),
        backoff_(options_.backoff_initial_ms, options_.backoff_max_ms,
                 options_.jitter_seed != 0
                     ? options_.jitter_seed
                     : static_cast<uint64_t>(Clock::now().time_since_epoch().count())) {}

  ~Loop() { curl_slist_free_all(headers_); }

  Status CheckModels(bool open_unreachable) { return pool_.CheckModels(open_unreachable); }

  Status Start() {
    VISA_RETURN_IF_ERROR(events_.Open());
    long max_conn = pool_.Capacity() + static_cast<long>(pool_.size()) + 8;
    curl_multi_setopt(events_.multi(), CURLMOPT_MAXCONNECTS, max_conn);
    MutexLock lock(&join_mu_);
    thread_ = std::thread([this] { Run(); });
    return Status::Ok();
  }

  Status Submit(VlmRequest request, DoneCallback done) VISA_EXCLUDES(mu_) {
    if (request.jpeg.empty()) return Status::InvalidArgument("VLM request: jpeg is empty");
    if (request.prompt.empty()) return Status::InvalidArgument("VLM request: prompt is empty");
    if (!done) return Status::InvalidArgument("VLM request: no done callback");
    auto call = std::make_unique<Job>();
    call->key = std::move(request.key);
    call->body = BuildChatBody(params_, request.jpeg, request.prompt);
    call->done = std::move(done);
    call->submitted = Clock::now();
    bool wake;
    {
      MutexLock lock(&mu_);
      if (stopping_) return Status::FailedPrecondition("VLM client is shutting down");
      // One wakeup per batch: a non-empty inbox has one pending already (the loop empties the
      // inbox under mu_ after it wakes). A wakeup per request cost the loop an extra turn for
      // each request submitted.
      wake = inbox_.empty();
      inbox_.push_back(std::move(call));
      ++outstanding_;
      submitted_total_.fetch_add(1, std::memory_order_relaxed);
    }
    if (wake) events_.Wake();
    return Status::Ok();
  }

  int FreeCapacity() const { return std::max(0, pool_.Capacity() - outstanding_.load()); }
  bool AnyEndpointHealthy() const { return pool_.Capacity() > 0; }
  int Outstanding() const { return outstanding_.load(); }

  ClientStats Stats() const {
    return stats_.Snapshot(submitted_total_.load(), outstanding_.load());
  }

  void Shutdown(std::chrono::milliseconds deadline) VISA_EXCLUDES(mu_, join_mu_) {
    {
      MutexLock lock(&mu_);
      if (!stopping_) {
        stopping_ = true;
        stop_deadline_ = Clock::now() + deadline;
      }
    }
    events_.Wake();
    MutexLock join_lock(&join_mu_);
    if (thread_.joinable()) thread_.join();
  }

 private:
  static curl_slist* MakeHeaders(const std::string& api_key) {
    curl_slist* h = curl_slist_append(nullptr, "Content-Type: application/json");
    h = curl_slist_append(h, "Expect:");
    if (!api_key.empty()) h = curl_slist_append(h, ("Authorization: Bearer " + api_key).c_str());
    return h;
  }

  void Log(const std::string& line) { log_.Log(line); }
  std::string Redact(std::string s) const { return log_.Redact(std::move(s)); }

  void Run() {
    while (true) {
      HandleFinished();
      const Clock::time_point now = Clock::now();
      const bool stopping = TakeInbox();
      if (stopping) {
        CancelWaiting();
        pool_.CancelProbes(events_.multi(), &easy_);
        if (now >= stop_deadline_seen_) CancelInFlight(now);
        if (calls_.empty()) break;
      } else {
        FireRetries(now);
        ExpireQueued(now);
        pool_.StartProbes(now, events_.multi(), &easy_);
        Dispatch(now);
      }
      events_.Wait(PollTimeoutMs(now, stopping));
    }
  }

  // Moves submitted calls into the queue; returns whether Shutdown has begun (and then takes
  // its deadline).
  bool TakeInbox() VISA_EXCLUDES(mu_) {
    std::vector<std::unique_ptr<Job>> in;
    bool stopping;
    {
      MutexLock lock(&mu_);
      in.swap(inbox_);
      stopping = stopping_;
      if (stopping) stop_deadline_seen_ = stop_deadline_;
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
    if (stopping) next = std::min(next, stop_deadline_seen_);
    if (!retries_.empty()) next = std::min(next, retries_.top().first);
    if (!pending_.empty()) next = std::min(next, now + std::chrono::milliseconds(100));
    next = pool_.NextCoolDownEnd(next);
    auto ms = std::chrono::duration_cast<std::chrono::milliseconds>(next - now).count();
    return static_cast<int>(std::clamp<int64_t>(ms + 1, 0, 1000));
  }

  void Dispatch(Clock::time_point now) {
    while (!pending_.empty()) {
      const int e = pool_.Pick();
      if (e < 0) return;
      Job* c = pending_.front();
      pending_.pop_front();
      StartAttempt(c, e, now);
    }
  }

  void StartAttempt(Job* c, int e, Clock::time_point now) {
    Endpoint& ep = pool_.at(e);
    CURL* easy = easy_.Take();
    c->easy = easy;
    c->endpoint = e;
    c->response.Reset(static_cast<size_t>(options_.max_response_bytes));
    c->retry_after.clear();
    c->attempt_start = now;
    ++c->attempts;
    SetCommonOptions(easy, ep.chat_url, headers_, options_.connect_timeout_ms, c->errbuf);
    curl_easy_setopt(easy, CURLOPT_POST, 1L);
    curl_easy_setopt(easy, CURLOPT_POSTFIELDS, c->body.data());
    curl_easy_setopt(easy, CURLOPT_POSTFIELDSIZE_LARGE, static_cast<curl_off_t>(c->body.size()));
    curl_easy_setopt(easy, CURLOPT_WRITEDATA, &c->response);
    curl_easy_setopt(easy, CURLOPT_HEADERFUNCTION, ReadRetryAfter);
    curl_easy_setopt(easy, CURLOPT_HEADERDATA, &c->retry_after);
    curl_easy_setopt(easy, CURLOPT_TIMEOUT_MS, static_cast<long>(options_.request_timeout_ms));
    curl_easy_setopt(easy, CURLOPT_PRIVATE, c);
    curl_multi_add_handle(events_.multi(), easy);
    ++ep.in_flight;
    stats_.SetInFlight(static_cast<size_t>(e), ep.in_flight);
  }

  void HandleFinished() {
    int left = 0;
    while (CURLMsg* m = curl_multi_info_read(events_.multi(), &left)) {
      if (m->msg != CURLMSG_DONE) continue;
      CURL* easy = m->easy_handle;
      const CURLcode rc = m->data.result;
      long http = 0;
      curl_easy_getinfo(easy, CURLINFO_RESPONSE_CODE, &http);
      curl_multi_remove_handle(events_.multi(), easy);
      easy_.Give(easy);
      const Clock::time_point now = Clock::now();
      if (const int i = pool_.TakeProbe(easy); i >= 0) {
        pool_.OnProbeDone(i, rc, static_cast<int>(http), now);
        continue;
      }
      char* priv = nullptr;
      curl_easy_getinfo(easy, CURLINFO_PRIVATE, &priv);
      OnAttemptDone(reinterpret_cast<Job*>(priv), rc, static_cast<int>(http), now);
    }
  }

  void OnAttemptDone(Job* c, CURLcode rc, int http, Clock::time_point now) {
    Endpoint& ep = pool_.at(c->endpoint);
    const auto e = static_cast<size_t>(c->endpoint);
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
      stats_.OnSucceeded(e, ep.in_flight, std::nullopt);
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
        stats_.OnSucceeded(e, ep.in_flight, r.latency_ms);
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
    stats_.OnFailedAttempt(e, ep.in_flight, retry, !failure.retryable, ep.breaker, why);
    if (opened) {
      pool_.UpdateCapacity();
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

  bool Stopping() VISA_EXCLUDES(mu_) {
    MutexLock lock(&mu_);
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
    stats_.OnFinished(r);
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
      curl_multi_remove_handle(events_.multi(), c->easy);
      easy_.Give(c->easy);
      c->easy = nullptr;
      Endpoint& ep = pool_.at(c->endpoint);
      --ep.in_flight;
      stats_.SetInFlight(static_cast<size_t>(c->endpoint), ep.in_flight);
      c->result.endpoint = ep.display;
      c->result.http_status = 0;
      c->result.latency_ms = MsBetween(c->attempt_start, now);
      c->result.status = Status::Cancelled("VLM client shut down; request to " + ep.display +
                                           " cancelled in flight");
      c->result.permanent = false;
      Finish(c, now);
    }
  }

  const VlmClientOptions options_;
  const std::string api_key_;
  const ChatParams params_;
  const ClientLog log_;
  curl_slist* const headers_;  // shared by every transfer; immutable after construction
  StatsBook stats_;            // Stats() from any thread; its own mutex
  EndpointPool pool_;          // event-loop thread only (Capacity(): any thread)
  // Declared before the transfers' easy handles (easy_), so cleaned up after them.
  CurlEvents events_;  // the multi handle: loop thread only; Wake() from any
  Mutex join_mu_;      // serializes concurrent Shutdown calls
  std::thread thread_ VISA_GUARDED_BY(join_mu_);

  // Shared with submitting threads.
  Mutex mu_;
  std::vector<std::unique_ptr<Job>> inbox_ VISA_GUARDED_BY(mu_);
  bool stopping_ VISA_GUARDED_BY(mu_) = false;
  Clock::time_point stop_deadline_ VISA_GUARDED_BY(mu_){};
  std::atomic<int> outstanding_{0};
  std::atomic<int64_t> submitted_total_{0};

  // Event-loop thread only.
  Clock::time_point stop_deadline_seen_{};  // stop_deadline_, taken with stopping_
  EasyPool easy_;
  std::unordered_map<Job*, std::unique_ptr<Job>> calls_;
  std::deque<Job*> pending_;
  using Timed = std::pair<Clock::time_point, Job*>;
  std::priority_queue<Timed, std::vector<Timed>, std::greater<Timed>> retries_;
  Backoff backoff_;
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

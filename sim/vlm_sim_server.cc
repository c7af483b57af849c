#include "sim/vlm_sim_server.h"

#include <netinet/in.h>
#include <netinet/tcp.h>
#include <sys/socket.h>

#include <atomic>
#include <chrono>
#include <cstdio>
#include <ctime>
#include <memory>
#include <unordered_map>
#include <vector>

#include <httplib.h>

#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include "core/checked_number.h"
#include "core/mutex.h"
#include "core/record_json.h"  // Hex64
#include "core/shard.h"        // Fnv1a64
#include "sim/vlm_sim_judge.h"
#include "vlm/base64.h"

namespace visa::sim {
namespace {

using Clock = std::chrono::steady_clock;
using nlohmann::json;

int64_t UnixMs() {
  return std::chrono::duration_cast<std::chrono::milliseconds>(
             std::chrono::system_clock::now().time_since_epoch())
      .count();
}

// What one chat request carried and how it was answered, for the log.
struct LogEntry {
  int64_t t_ms = 0;
  std::string path;
  int status = 0;
  std::string outcome;
  std::string image_hash;
  std::string image_type;  // the data URL's media type, e.g. "image/png"
  int occurrence = -1;
  int in_flight = 0;
  double injected_latency_ms = 0;
  double handle_ms = 0;
  std::string auth = "none";
  int remote_port = 0;
  std::string model;
  json temperature, max_tokens, seed;
  bool response_format = false;
  std::string cls;
  std::string finish_reason;
};

// The data URL of the first image part of the first user message, or "" when none.
std::string ImageUrlOf(const json& body) {
  auto messages = body.find("messages");
  if (messages == body.end() || !messages->is_array()) return "";
  for (const json& m : *messages) {
    if (!m.is_object()) continue;
    auto content = m.find("content");
    if (content == m.end() || !content->is_array()) continue;
    for (const json& part : *content) {
      if (!part.is_object() || part.value("type", "") != "image_url") continue;
      auto iu = part.find("image_url");
      if (iu == part.end()) continue;
      if (iu->is_string()) return iu->get<std::string>();
      if (iu->is_object() && iu->contains("url") && (*iu)["url"].is_string()) {
        return (*iu)["url"].get<std::string>();
      }
    }
  }
  return "";
}

}  // namespace

class VlmSimulator::Impl {
 public:
  explicit Impl(SimOptions o) : o_(std::move(o)) {}

  ~Impl() {
    if (log_ != nullptr) std::fclose(log_);
  }

  StatusOr<int> Bind() {
    if (!o_.log_path.empty()) {
      log_ = std::fopen(o_.log_path.c_str(), "a");
      if (log_ == nullptr) {
        return Status::InvalidArgument("--log: cannot open " + o_.log_path + " for writing");
      }
    }
    const int threads = std::max(4, o_.threads);
    svr_.new_task_queue = [threads] { return new httplib::ThreadPool(threads); };
    svr_.set_keep_alive_max_count(1000000);
    svr_.set_keep_alive_timeout(30);
    svr_.set_payload_max_length(64u << 20);
    svr_.set_socket_options([this](socket_t sock) {
      httplib::default_socket_options(sock);
      // Inherited by accepted sockets on Linux: without it, headers and body leave in two
      // segments and the client's delayed ACK adds ~40 ms to every answer (Nagle).
      int one = 1;
      ::setsockopt(sock, IPPROTO_TCP, TCP_NODELAY, &one, sizeof one);
      listen_fd_ = sock;
    });
    svr_.Post("/v1/chat/completions",
              [this](const httplib::Request& q, httplib::Response& r) { Chat(q, r); });
    svr_.Get("/v1/models",
             [this](const httplib::Request& q, httplib::Response& r) { Models(q, r); });
    svr_.Get("/health", [this](const httplib::Request& q, httplib::Response& r) {
      r.status = 200;
      LogEntry e = Entry(q);
      e.status = 200;
      e.outcome = "ok";
      Write(e);
    });
    int port = o_.port == 0 ? svr_.bind_to_any_port(o_.host) : o_.port;
    if (o_.port != 0 && !svr_.bind_to_port(o_.host, o_.port)) port = -1;
    if (port <= 0) {
      return Status::Unavailable("cannot listen on " + o_.host + ":" + std::to_string(o_.port));
    }
    // cpp-httplib listens with a backlog of 5: widen it so a burst of connects is not dropped.
    if (listen_fd_ >= 0) ::listen(listen_fd_, 1024);
    return port;
  }

  void Serve() { svr_.listen_after_bind(); }

  void Stop() VISA_EXCLUDES(mu_, sleep_mu_, log_mu_) {
    {
      MutexLock lock(&mu_);
      stopping_ = true;
    }
    cv_.NotifyAll();
    {
      MutexLock lock(&sleep_mu_);
      sleep_stop_ = true;
    }
    sleep_cv_.NotifyAll();
    svr_.stop();
    MutexLock lock(&log_mu_);
    if (log_ != nullptr) std::fflush(log_);
  }

 private:
  LogEntry Entry(const httplib::Request& q) {
    LogEntry e;
    e.t_ms = UnixMs();
    e.path = q.path;
    e.remote_port = q.remote_port;
    return e;
  }

  void Write(const LogEntry& e) {
    if (log_ == nullptr) return;
    json j = {{"t_ms", e.t_ms},
              {"path", e.path},
              {"status", e.status},
              {"outcome", e.outcome},
              {"image_hash", e.image_hash},
              {"image_type", e.image_type},
              {"occurrence", e.occurrence},
              {"in_flight", e.in_flight},
              {"injected_latency_ms", e.injected_latency_ms},
              {"handle_ms", e.handle_ms},
              {"auth", e.auth},
              {"remote_port", e.remote_port},
              {"model", e.model},
              {"temperature", e.temperature},
              {"max_tokens", e.max_tokens},
              {"seed", e.seed},
              {"response_format", e.response_format},
              {"class", e.cls},
              {"finish_reason", e.finish_reason}};
    std::string line = j.dump();
    line.push_back('\n');
    MutexLock lock(&log_mu_);
    std::fwrite(line.data(), 1, line.size(), log_);
    std::fflush(log_);
  }

  void Error(httplib::Response& r, int status, const std::string& type, const std::string& msg) {
    json err = {{"message", msg}, {"type", type}, {"param", nullptr}, {"code", status}};
    json body;
    if (o_.old_error_shape) {
      body = err;
      body["object"] = "error";
    } else {
      body = {{"error", err}};
    }
    r.status = status;
    r.set_content(body.dump(), "application/json");
  }

  // Checks the bearer token when a key is configured; answers 401 when it is wrong.
  bool Authorized(const httplib::Request& q, httplib::Response& r, LogEntry* e) {
    if (o_.api_key.empty()) return true;
    const std::string got = q.get_header_value("Authorization");
    if (got == "Bearer " + o_.api_key) {
      e->auth = "ok";
      return true;
    }
    e->auth = got.empty() ? "missing" : "wrong";
    Error(r, 401, "AuthenticationError", "Unauthorized");
    e->status = 401;
    e->outcome = "unauthorized";
    return false;
  }

  void Models(const httplib::Request& q, httplib::Response& r) {
    LogEntry e = Entry(q);
    if (Authorized(q, r, &e)) {
      json body = {{"object", "list"},
                   {"data", json::array({{{"id", o_.model},
                                          {"object", "model"},
                                          {"created", 0},
                                          {"owned_by", "visa-vlm-sim"},
                                          {"max_model_len", 8192}}})}};
      r.status = 200;
      r.set_content(body.dump(), "application/json");
      e.status = 200;
      e.outcome = "ok";
    }
    Write(e);
  }

  // Sleeps until `until`, waking early when the simulator stops. False when stopping. On a
  // mutex of its own, so that a wave of requests waking together does not queue behind the
  // admission and occurrence bookkeeping.
  bool SleepUntil(Clock::time_point until) VISA_EXCLUDES(sleep_mu_) {
    if (until <= Clock::now()) return !stopping();
    MutexLock lock(&sleep_mu_);
    while (!sleep_stop_ && sleep_cv_.WaitUntil(&sleep_mu_, until)) {
    }
    return !sleep_stop_;
  }
  bool Sleep(double ms) {
    return SleepUntil(Clock::now() + std::chrono::microseconds(static_cast<int64_t>(ms * 1000)));
  }
  bool stopping() VISA_EXCLUDES(sleep_mu_) {
    MutexLock lock(&sleep_mu_);
    return sleep_stop_;
  }

  void Chat(const httplib::Request& q, httplib::Response& r) {
    const Clock::time_point t0 = Clock::now();
    LogEntry e = Entry(q);
    e.in_flight = ++in_flight_;
    Handle(q, r, &e, t0);
    --in_flight_;
    e.handle_ms = std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
    e.status = r.status;
    Write(e);
  }

  void Handle(const httplib::Request& q, httplib::Response& r, LogEntry* e,
              Clock::time_point arrival) {
    if (!Authorized(q, r, e)) return;
    json body = json::parse(q.body, nullptr, false);
    if (body.is_discarded() || !body.is_object()) {
      e->outcome = "bad_request";
      return Error(r, 400, "BadRequestError", "request body is not a JSON object");
    }
    e->model = body.value("model", "");
    e->temperature = body.value("temperature", json());
    e->max_tokens = body.contains("max_tokens") ? body["max_tokens"]
                                                : body.value("max_completion_tokens", json());
    e->seed = body.value("seed", json());
    e->response_format = body.contains("response_format");
    if (e->model != o_.model) {
      e->outcome = "unknown_model";
      return Error(r, 404, "NotFoundError", "The model `" + e->model + "` does not exist.");
    }
    const std::string url = ImageUrlOf(body);
    const size_t comma = url.find(',');
    if (url.rfind("data:image/", 0) != 0 || comma == std::string::npos ||
        url.compare(comma - 7, 7, ";base64") != 0) {
      e->outcome = "bad_request";
      return Error(r, 400, "BadRequestError",
                   "expected one image as a data:image/...;base64 URL in the user message");
    }
    e->image_type = url.substr(5, comma - 7 - 5);  // "data:" <type> ";base64,"
    StatusOr<std::string> bytes = vlm::Base64Decode(std::string_view(url).substr(comma + 1));
    if (!bytes.ok()) {
      e->outcome = "bad_request";
      return Error(r, 400, "BadRequestError", "image data URL: " + bytes.status().message());
    }
    const uint64_t hash = Fnv1a64(*bytes);
    e->image_hash = Hex64(hash);
    {
      MutexLock lock(&mu_);
      e->occurrence = occurrences_[hash]++;
    }
    cv::Mat img;
    if (!o_.hash_answers) {
      img = cv::imdecode(cv::_InputArray(reinterpret_cast<const uchar*>(bytes->data()),
                                         static_cast<int>(bytes->size())),
                         cv::IMREAD_COLOR);
      if (img.empty()) {
        e->outcome = "bad_request";
        return Error(r, 400, "BadRequestError", "the image could not be decoded");
      }
    }

    // Admission: beyond the concurrency limit, queue (vLLM) or reject (admission control).
    if (o_.max_concurrency > 0) {
      bool rejected = false;
      {
        MutexLock lock(&mu_);
        if (active_ >= o_.max_concurrency && o_.reject_overload) {
          rejected = true;
        } else {
          while (active_ >= o_.max_concurrency && !stopping_) cv_.Wait(&mu_);
          ++active_;
        }
      }
      if (rejected) {
        e->outcome = "overload_503";
        return Error(r, 503, "ServiceUnavailableError",
                     "Service Unavailable: the request queue is full");
      }
    }
    Answer(r, e, hash, img, arrival);
    if (o_.max_concurrency > 0) {
      {
        MutexLock lock(&mu_);
        --active_;
      }
      cv_.NotifyAll();
    }
  }

  // The added latency counts from the request's arrival and the judging happens within it,
  // as an engine's decode time would: a wave of requests arriving together is answered
  // `latency` after arrival, not `latency` plus the time the cores took to judge the wave.
  void Answer(httplib::Response& r, LogEntry* e, uint64_t hash, const cv::Mat& img,
              Clock::time_point arrival) {
    const Decision d = Decide(o_.faults, o_.seed, hash, e->occurrence);
    e->injected_latency_ms = d.latency_ms;
    e->outcome = std::string(FaultName(d.fault));
    const bool answers = d.fault != Fault::kHttp400 && d.fault != Fault::kHttp429 &&
                         d.fault != Fault::kHttp500 && d.fault != Fault::kHttp503;
    std::string content;
    if (answers) content = AnswerBody(e, d, hash, img);
    const auto until =
        arrival + std::chrono::microseconds(static_cast<int64_t>(d.latency_ms * 1000));
    if (!SleepUntil(until)) return Error(r, 503, "ServiceUnavailableError", "shutting down");
    switch (d.fault) {
      case Fault::kHttp400:
        return Error(r, 400, "BadRequestError",
                     "This model's maximum context length is 8192 tokens. However, you "
                     "requested 9000 tokens in the messages. Please reduce the length.");
      case Fault::kHttp429:
        r.set_header("Retry-After", std::to_string(o_.retry_after_s));
        return Error(r, 429, "RateLimitError", "Rate limit reached; retry later");
      case Fault::kHttp500:
        return Error(r, 500, "InternalServerError", "Internal server error (simulated)");
      case Fault::kHttp503:
        return Error(r, 503, "ServiceUnavailableError",
                     "Service Unavailable: the engine is overloaded (simulated)");
      case Fault::kStall:
        if (!Sleep(o_.stall_ms)) return Error(r, 503, "ServiceUnavailableError", "shutting down");
        break;
      default:
        break;
    }
    r.status = 200;
    if (d.fault == Fault::kOversized) return Oversized(r, *e);
    if (d.fault == Fault::kDrop) {
      // Headers promise a body; the connection closes before any of it is sent.
      r.set_content_provider(content.size(), "application/json",
                             [](size_t, size_t, httplib::DataSink&) { return false; });
      return;
    }
    r.set_content(std::move(content), "application/json");
  }

  // A chat completion whose content is oversized_bytes of text: a model that never stops, or
  // a hostile endpoint. Sent chunked as it is made, so the simulator holds 64 KiB of it; a
  // client that stops reading ends it (the write fails).
  void Oversized(httplib::Response& r, const LogEntry& e) {
    const std::string head =
        "{\"id\":\"chatcmpl-sim-" + e.image_hash +
        "\",\"object\":\"chat.completion\",\"created\":" + std::to_string(UnixMs() / 1000) +
        ",\"model\":" + json(o_.model).dump() +
        ",\"choices\":[{\"index\":0,\"message\":{\"role\":\"assistant\","
        "\"content\":\"";
    const std::string tail =
        "\"},\"finish_reason\":\"stop\"}],\"usage\":{\"prompt_tokens\":64,"
        "\"completion_tokens\":1,\"total_tokens\":65}}";
    const size_t body_end = head.size() + static_cast<size_t>(o_.oversized_bytes);
    auto filler = std::make_shared<std::string>();
    while (filler->size() < (64u << 10)) filler->append("The object is a car seen from behind. ");
    r.set_chunked_content_provider("application/json", [this, head, tail, body_end, filler](
                                                           size_t offset, httplib::DataSink& sink) {
      if (stopping()) return false;
      if (offset == 0) return sink.write(head.data(), head.size());
      if (offset < body_end) {
        return sink.write(filler->data(), std::min(filler->size(), body_end - offset));
      }
      if (!sink.write(tail.data(), tail.size())) return false;
      sink.done();
      return true;
    });
  }

  // The chat completion body: the judge's answer in the form the fault asks for.
  std::string AnswerBody(LogEntry* e, const Decision& d, uint64_t hash, const cv::Mat& img) {
    const uint64_t answer_seed = Mix64(o_.seed ^ hash);
    SimAnswer a = o_.hash_answers ? HashedAnswer(answer_seed) : JudgeCrop(img, answer_seed);
    e->cls = std::string(ObjectClassName(a.cls));
    std::string finish;
    const bool prompt_spelling = (answer_seed >> 7) % 5 == 0;
    std::string text =
        WriteAnswer(SimAnswerToJson(a, prompt_spelling), d.fault, o_.faults, answer_seed, &finish);
    e->finish_reason = finish;
    // A request's max_tokens is any JSON integer; one an int cannot hold counts as the default.
    const int max_tokens = IntOfJson(e->max_tokens).value_or(340);
    // Hashed answers: the image tokens of a typical 128x128 crop.
    const int prompt_tokens = 64 + (o_.hash_answers ? 20 : img.cols * img.rows / (28 * 28));
    const int completion_tokens =
        finish == "length" ? max_tokens : static_cast<int>(text.size() / 4 + 1);
    json body = {{"id", "chatcmpl-sim-" + e->image_hash + "-" + std::to_string(e->occurrence)},
                 {"object", "chat.completion"},
                 {"created", UnixMs() / 1000},
                 {"model", o_.model},
                 {"choices", json::array({{{"index", 0},
                                           {"message", {{"role", "assistant"}, {"content", text}}},
                                           {"finish_reason", finish}}})},
                 {"usage",
                  {{"prompt_tokens", prompt_tokens},
                   {"completion_tokens", completion_tokens},
                   {"total_tokens", prompt_tokens + completion_tokens}}}};
    return body.dump();
  }

  const SimOptions o_;
  httplib::Server svr_;
  socket_t listen_fd_ = -1;

  Mutex log_mu_;
  std::FILE* log_ VISA_PT_GUARDED_BY(log_mu_) = nullptr;  // set by Bind, before serving

  std::atomic<int> in_flight_{0};
  Mutex mu_;
  CondVar cv_;
  bool stopping_ VISA_GUARDED_BY(mu_) = false;
  int active_ VISA_GUARDED_BY(mu_) = 0;
  std::unordered_map<uint64_t, int> occurrences_ VISA_GUARDED_BY(mu_);
  Mutex sleep_mu_;
  CondVar sleep_cv_;
  bool sleep_stop_ VISA_GUARDED_BY(sleep_mu_) = false;
};

VlmSimulator::VlmSimulator(SimOptions options)
    : impl_(std::make_unique<Impl>(std::move(options))) {}
VlmSimulator::~VlmSimulator() = default;
StatusOr<int> VlmSimulator::Bind() { return impl_->Bind(); }
void VlmSimulator::Serve() { impl_->Serve(); }
void VlmSimulator::Stop() { impl_->Stop(); }

}  // namespace visa::sim

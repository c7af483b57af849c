#include "vlm/transfer.h"

#include <cctype>
#include <utility>

#include "vlm/chat_json.h"
#include "vlm/retry_policy.h"

namespace visa::vlm {

double MsBetween(Clock::time_point a, Clock::time_point b) {
  return std::chrono::duration<double, std::milli>(b - a).count();
}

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

size_t ReadRetryAfter(char* data, size_t size, size_t n, void* out) {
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

std::string ServerMessage(const std::string& body) {
  std::string m = ErrorMessageOf(body);
  if (!m.empty()) return m;
  std::string s = body.substr(0, 200);
  for (char& c : s) {
    if (c == '\n' || c == '\r') c = ' ';
  }
  return s;
}

EasyPool::~EasyPool() {
  for (CURL* e : free_) curl_easy_cleanup(e);
}

CURL* EasyPool::Take() {
  if (free_.empty()) return curl_easy_init();
  CURL* e = free_.back();
  free_.pop_back();
  curl_easy_reset(e);
  return e;
}

void SetCommonOptions(CURL* e, const std::string& url, curl_slist* headers, int connect_timeout_ms,
                      char* errbuf) {
  curl_easy_setopt(e, CURLOPT_URL, url.c_str());
  curl_easy_setopt(e, CURLOPT_HTTPHEADER, headers);
  curl_easy_setopt(e, CURLOPT_WRITEFUNCTION, AppendBody);
  curl_easy_setopt(e, CURLOPT_CONNECTTIMEOUT_MS, static_cast<long>(connect_timeout_ms));
  curl_easy_setopt(e, CURLOPT_NOSIGNAL, 1L);
  curl_easy_setopt(e, CURLOPT_HTTP_VERSION, static_cast<long>(CURL_HTTP_VERSION_1_1));
  curl_easy_setopt(e, CURLOPT_TCP_KEEPALIVE, 1L);
  curl_easy_setopt(e, CURLOPT_ERRORBUFFER, errbuf);
  errbuf[0] = 0;
}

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

std::string ClientLog::Redact(std::string s) const {
  if (api_key_.empty()) return s;
  for (size_t p = s.find(api_key_); p != std::string::npos; p = s.find(api_key_, p)) {
    s.replace(p, api_key_.size(), "<redacted>");
  }
  return s;
}

}  // namespace visa::vlm

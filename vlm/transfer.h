// The libcurl pieces the VLM client's parts share (vlm_client.cc, endpoint_pool.cc): an answer
// body read up to a limit, the Retry-After header, the options every transfer sets, a pool of
// reusable easy handles, the blocking GET /models of the start-up check, and the log that never
// carries the API key. Internal to visa::vlm (VlmClient is the interface).
//
//   EasyPool pool;
//   CURL* e = pool.Take();
//   SetCommonOptions(e, url, headers, connect_timeout_ms, errbuf);
//   ...  // run it on the multi handle
//   pool.Give(e);
//
// Ownership: EasyPool owns the handles given back to it (cleaned up with it).
// Thread safety: EasyPool and the handles belong to the client's event-loop thread; FetchModels
// is a blocking call of its own (Create runs it before the loop starts); ClientLog is immutable
// and safe from any thread, its sink is called on the caller's thread.
#ifndef VISA_VLM_TRANSFER_H_
#define VISA_VLM_TRANSFER_H_

#include <curl/curl.h>

#include <chrono>
#include <cstddef>
#include <functional>
#include <string>
#include <string_view>
#include <vector>

#include "core/status.h"

namespace visa::vlm {

using Clock = std::chrono::steady_clock;

double MsBetween(Clock::time_point a, Clock::time_point b);

// A GET /models answer is a short list; a longer one is not read.
inline constexpr size_t kMaxModelsBytes = 1 << 20;
// What an oversized answer keeps of its body (VlmResult::content).
inline constexpr size_t kOversizedPrefixBytes = 4096;

// A response body, read up to `limit` bytes: past it the write callback (AppendBody) keeps the
// first `limit` bytes, sets `over` and stops the transfer (libcurl ends it with
// CURLE_WRITE_ERROR), so nothing larger is ever buffered.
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

// CURLOPT_WRITEFUNCTION into a BodySink (CURLOPT_WRITEDATA).
size_t AppendBody(char* data, size_t size, size_t n, void* sink);
// CURLOPT_HEADERFUNCTION keeping the value of a Retry-After header in a std::string
// (CURLOPT_HEADERDATA).
size_t ReadRetryAfter(char* data, size_t size, size_t n, void* out);

std::string StripSlash(std::string url);

// The server's message of a failed answer: the error object's message, else the start of the
// body (a proxy's HTML page, a plain-text 503).
std::string ServerMessage(const std::string& body);

// Reusable easy handles: Take one (reset, or new), Give it back when its transfer is done.
class EasyPool {
 public:
  EasyPool() = default;
  EasyPool(const EasyPool&) = delete;
  EasyPool& operator=(const EasyPool&) = delete;
  ~EasyPool();

  CURL* Take();
  void Give(CURL* e) { free_.push_back(e); }

 private:
  std::vector<CURL*> free_;
};

// The options every transfer of the client sets: URL, headers, body sink callback, connect
// timeout, no signals, HTTP/1.1, TCP keep-alive, the error buffer (cleared).
void SetCommonOptions(CURL* e, const std::string& url, curl_slist* headers, int connect_timeout_ms,
                      char* errbuf);

// GET {base}/models synchronously (at Create). Fills *ids or returns why not: UNAVAILABLE when
// it cannot be reached or answers a retryable status, the status's own code otherwise, each
// message naming the endpoint (`display`) and a hint for the usual mistakes.
Status FetchModels(const std::string& models_url, const std::string& display, curl_slist* headers,
                   int connect_timeout_ms, int timeout_ms, std::vector<std::string>* ids);

// The client's warning log with the API key removed from every line (a server may echo it).
class ClientLog {
 public:
  ClientLog(std::function<void(std::string_view line)> sink, std::string api_key)
      : sink_(std::move(sink)), api_key_(std::move(api_key)) {}

  void Log(const std::string& line) const {
    if (sink_) sink_(Redact(line));
  }
  // `s` with every occurrence of the API key replaced by "<redacted>".
  std::string Redact(std::string s) const;

 private:
  const std::function<void(std::string_view line)> sink_;
  const std::string api_key_;
};

}  // namespace visa::vlm

#endif  // VISA_VLM_TRANSFER_H_

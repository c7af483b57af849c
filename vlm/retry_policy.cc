#include "vlm/retry_policy.h"

#include <curl/curl.h>

#include <algorithm>
#include <charconv>
#include <string>

namespace visa::vlm {

FailureClass ClassifyHttpStatus(int s) {
  switch (s) {
    case 400:
    case 422:
      return {StatusCode::kInvalidArgument, false, false};
    case 401:
      return {StatusCode::kUnauthenticated, false, false};
    case 403:
      return {StatusCode::kPermissionDenied, false, false};
    case 404:
      return {StatusCode::kNotFound, false, false};
    case 408:
      return {StatusCode::kDeadlineExceeded, true, true};
    case 429:
      return {StatusCode::kResourceExhausted, true, false};
    case 501:
      return {StatusCode::kFailedPrecondition, false, false};
    default:
      break;
  }
  if (s >= 500 && s <= 599) return {StatusCode::kUnavailable, true, true};
  return {StatusCode::kFailedPrecondition, false, false};
}

FailureClass ClassifyTransportError(int curl_code) {
  switch (static_cast<CURLcode>(curl_code)) {
    case CURLE_OPERATION_TIMEDOUT:
      return {StatusCode::kDeadlineExceeded, true, true};
    case CURLE_COULDNT_CONNECT:
    case CURLE_COULDNT_RESOLVE_HOST:
    case CURLE_COULDNT_RESOLVE_PROXY:
    case CURLE_GOT_NOTHING:
    case CURLE_PARTIAL_FILE:
    case CURLE_RECV_ERROR:
    case CURLE_SEND_ERROR:
    case CURLE_WEIRD_SERVER_REPLY:
    case CURLE_HTTP2:
    case CURLE_HTTP2_STREAM:
    case CURLE_BAD_CONTENT_ENCODING:
    case CURLE_SSL_CONNECT_ERROR:
      return {StatusCode::kUnavailable, true, true};
    default:
      return {StatusCode::kFailedPrecondition, false, false};
  }
}

std::optional<int64_t> ParseRetryAfterMs(std::string_view value, std::time_t now_unix) {
  while (!value.empty() && (value.front() == ' ' || value.front() == '\t')) value.remove_prefix(1);
  while (!value.empty() && (value.back() == ' ' || value.back() == '\r' || value.back() == '\n'))
    value.remove_suffix(1);
  if (value.empty()) return std::nullopt;
  int64_t seconds = 0;
  auto [end, ec] = std::from_chars(value.data(), value.data() + value.size(), seconds);
  // A server may ask for any number of seconds; past kMaxRetryAfterS the product would overflow,
  // so the wait is held there (callers cap it far lower).
  constexpr int64_t kMaxRetryAfterS = int64_t{1} << 40;
  if (ec == std::errc() && end == value.data() + value.size()) {
    if (seconds < 0) return std::nullopt;
    return std::min(seconds, kMaxRetryAfterS) * 1000;
  }
  std::string date(value);
  std::time_t when = curl_getdate(date.c_str(), nullptr);
  if (when < 0) return std::nullopt;
  const int64_t ahead = static_cast<int64_t>(when) - static_cast<int64_t>(now_unix);
  return std::clamp<int64_t>(ahead, 0, kMaxRetryAfterS) * 1000;
}

Backoff::Backoff(int initial_ms, int max_ms, uint64_t seed)
    : initial_ms_(std::max(1, initial_ms)), max_ms_(std::max(initial_ms_, max_ms)), rng_(seed) {}

int64_t Backoff::DelayMs(int attempts_made, std::optional<int64_t> retry_after_ms,
                         int64_t max_retry_after_ms) {
  const int shift = std::clamp(attempts_made - 1, 0, 30);
  const double base = std::min<double>(max_ms_, static_cast<double>(initial_ms_) * (1LL << shift));
  std::uniform_real_distribution<double> u(0.5, 1.0);
  const auto delay = static_cast<int64_t>(base * u(rng_));
  if (retry_after_ms) {
    const int64_t asked = std::min(*retry_after_ms, max_retry_after_ms);
    if (asked >= delay) {
      std::uniform_real_distribution<double> extra(0.0, 0.1);
      return asked + static_cast<int64_t>(static_cast<double>(asked) * extra(rng_));
    }
  }
  return delay;
}

}  // namespace visa::vlm

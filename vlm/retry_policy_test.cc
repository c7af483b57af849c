#include "vlm/retry_policy.h"

#include <curl/curl.h>
#include <gtest/gtest.h>

namespace visa::vlm {
namespace {

TEST(RetryPolicy, TransientStatusesAreRetried) {
  for (int s : {408, 429, 500, 502, 503, 504}) {
    EXPECT_TRUE(ClassifyHttpStatus(s).retryable) << s;
  }
  EXPECT_EQ(ClassifyHttpStatus(503).code, StatusCode::kUnavailable);
  EXPECT_EQ(ClassifyHttpStatus(429).code, StatusCode::kResourceExhausted);
  EXPECT_FALSE(ClassifyHttpStatus(429).counts_for_breaker);  // busy, not broken
  EXPECT_TRUE(ClassifyHttpStatus(500).counts_for_breaker);
}

TEST(RetryPolicy, PermanentStatusesAreNotRetried) {
  EXPECT_EQ(ClassifyHttpStatus(400).code, StatusCode::kInvalidArgument);
  EXPECT_EQ(ClassifyHttpStatus(422).code, StatusCode::kInvalidArgument);
  EXPECT_EQ(ClassifyHttpStatus(404).code, StatusCode::kNotFound);
  EXPECT_EQ(ClassifyHttpStatus(401).code, StatusCode::kUnauthenticated);
  for (int s : {400, 401, 403, 404, 405, 422, 501}) {
    EXPECT_FALSE(ClassifyHttpStatus(s).retryable) << s;
    EXPECT_FALSE(ClassifyHttpStatus(s).counts_for_breaker) << s;
  }
}

// The lines of the retry policy, on both sides: 5xx (but 501) is retried and counts for the
// breaker, 499 and 600 are not; 429 is retried without counting (busy, not broken), its
// neighbours are not retried.
TEST(RetryPolicy, RetryBoundariesAt429And500And599) {
  EXPECT_FALSE(ClassifyHttpStatus(499).retryable);
  EXPECT_TRUE(ClassifyHttpStatus(500).retryable);
  EXPECT_TRUE(ClassifyHttpStatus(599).retryable);
  EXPECT_TRUE(ClassifyHttpStatus(599).counts_for_breaker);
  EXPECT_FALSE(ClassifyHttpStatus(600).retryable);
  EXPECT_FALSE(ClassifyHttpStatus(428).retryable);
  EXPECT_TRUE(ClassifyHttpStatus(429).retryable);
  EXPECT_FALSE(ClassifyHttpStatus(430).retryable);
  EXPECT_FALSE(ClassifyHttpStatus(200 + 299).retryable);
}

TEST(RetryPolicy, TimeoutsAndConnectionErrorsAreRetried) {
  EXPECT_EQ(ClassifyTransportError(CURLE_OPERATION_TIMEDOUT).code, StatusCode::kDeadlineExceeded);
  for (CURLcode c : {CURLE_OPERATION_TIMEDOUT, CURLE_COULDNT_CONNECT, CURLE_GOT_NOTHING,
                     CURLE_PARTIAL_FILE, CURLE_RECV_ERROR, CURLE_SEND_ERROR}) {
    EXPECT_TRUE(ClassifyTransportError(c).retryable) << c;
    EXPECT_TRUE(ClassifyTransportError(c).counts_for_breaker) << c;
  }
  EXPECT_FALSE(ClassifyTransportError(CURLE_URL_MALFORMAT).retryable);
  EXPECT_FALSE(ClassifyTransportError(CURLE_UNSUPPORTED_PROTOCOL).retryable);
}

TEST(RetryPolicy, ReadsRetryAfterSecondsAndDates) {
  EXPECT_EQ(ParseRetryAfterMs(" 3\r\n", 0), 3000);
  EXPECT_EQ(ParseRetryAfterMs("0", 0), 0);
  EXPECT_EQ(ParseRetryAfterMs("", 0), std::nullopt);
  EXPECT_EQ(ParseRetryAfterMs("soon", 0), std::nullopt);
  EXPECT_EQ(ParseRetryAfterMs("-1", 0), std::nullopt);
  // Seconds whose milliseconds overflow int64 are held at 2^40 s (the product was undefined).
  EXPECT_EQ(ParseRetryAfterMs("9223372036854775807", 0), (int64_t{1} << 40) * 1000);
  EXPECT_EQ(ParseRetryAfterMs("9223372036854775808", 0), std::nullopt);  // not an int64 at all
  // Wed, 21 Oct 2015 07:28:00 GMT = 1445412480.
  EXPECT_EQ(ParseRetryAfterMs("Wed, 21 Oct 2015 07:28:00 GMT", 1445412470), 10000);
  EXPECT_EQ(ParseRetryAfterMs("Wed, 21 Oct 2015 07:28:00 GMT", 1445412490), 0);
}

TEST(RetryPolicy, BackoffGrowsExponentiallyWithJitterAndCap) {
  Backoff b(100, 1000, 42);
  for (int trial = 0; trial < 50; ++trial) {
    int64_t d1 = b.DelayMs(1, std::nullopt, 60000);
    int64_t d3 = b.DelayMs(3, std::nullopt, 60000);
    int64_t d9 = b.DelayMs(9, std::nullopt, 60000);
    EXPECT_GE(d1, 50);
    EXPECT_LE(d1, 100);
    EXPECT_GE(d3, 200);
    EXPECT_LE(d3, 400);
    EXPECT_GE(d9, 500);  // capped at 1000, jittered
    EXPECT_LE(d9, 1000);
  }
}

TEST(RetryPolicy, BackoffHonorsRetryAfterUpToItsCap) {
  Backoff b(100, 1000, 1);
  for (int trial = 0; trial < 20; ++trial) {
    int64_t d = b.DelayMs(1, 2000, 60000);
    EXPECT_GE(d, 2000);
    EXPECT_LE(d, 2200);
    EXPECT_LE(b.DelayMs(1, 999999, 5000), 5500);
    EXPECT_LE(b.DelayMs(1, 0, 5000), 100);  // a shorter Retry-After keeps the backoff
  }
}

}  // namespace
}  // namespace visa::vlm

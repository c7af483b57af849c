#include "vlm/circuit_breaker.h"

#include <gtest/gtest.h>

namespace visa::vlm {
namespace {

using std::chrono::milliseconds;

TEST(CircuitBreaker, OpensAfterThresholdConsecutiveFailures) {
  CircuitBreaker b(3, 100, 1000);
  auto t = CircuitBreaker::Clock::now();
  EXPECT_FALSE(b.OnFailure(t));
  EXPECT_FALSE(b.OnFailure(t));
  b.OnSuccess();  // resets the count
  EXPECT_FALSE(b.OnFailure(t));
  EXPECT_FALSE(b.OnFailure(t));
  EXPECT_TRUE(b.AllowsWork());
  EXPECT_TRUE(b.OnFailure(t));
  EXPECT_EQ(b.state(), BreakerState::kOpen);
  EXPECT_FALSE(b.AllowsWork());
  EXPECT_EQ(b.opens(), 1);
  EXPECT_FALSE(b.ProbeDue(t + milliseconds(99)));
  EXPECT_TRUE(b.ProbeDue(t + milliseconds(100)));
}

TEST(CircuitBreaker, GoodProbeClosesOnTrialBadProbeDoublesTheCoolDown) {
  CircuitBreaker b(2, 100, 250);
  auto t = CircuitBreaker::Clock::now();
  b.OnFailure(t);
  b.OnFailure(t);
  ASSERT_EQ(b.state(), BreakerState::kOpen);
  b.OnProbeStarted();
  EXPECT_EQ(b.state(), BreakerState::kProbing);
  EXPECT_FALSE(b.AllowsWork());
  b.OnProbeResult(false, t);  // re-opened: 200 ms now
  EXPECT_EQ(b.state(), BreakerState::kOpen);
  EXPECT_FALSE(b.ProbeDue(t + milliseconds(199)));
  EXPECT_TRUE(b.ProbeDue(t + milliseconds(200)));
  b.OnProbeStarted();
  b.OnProbeResult(false, t);  // capped at 250
  EXPECT_TRUE(b.ProbeDue(t + milliseconds(250)));
  b.OnProbeStarted();
  b.OnProbeResult(true, t);
  EXPECT_TRUE(b.AllowsWork());
  EXPECT_TRUE(b.OnFailure(t));  // on trial: one failure re-opens it
  b.OnProbeStarted();
  b.OnProbeResult(true, t);
  b.OnSuccess();  // a real success: back to a full count
  EXPECT_FALSE(b.OnFailure(t));
  EXPECT_EQ(b.opens(), 4);
}

TEST(CircuitBreaker, ForceOpenPausesAtOnceAndAGoodProbeCloses) {
  CircuitBreaker b(5, 100, 1000);
  auto t = CircuitBreaker::Clock::now();
  b.ForceOpen(t);
  EXPECT_EQ(b.state(), BreakerState::kOpen);
  EXPECT_FALSE(b.AllowsWork());
  EXPECT_EQ(b.opens(), 1);
  EXPECT_FALSE(b.ProbeDue(t + milliseconds(99)));
  ASSERT_TRUE(b.ProbeDue(t + milliseconds(100)));
  b.OnProbeStarted();
  b.OnProbeResult(true, t);
  EXPECT_TRUE(b.AllowsWork());
}

TEST(CircuitBreaker, Names) {
  EXPECT_EQ(BreakerStateName(BreakerState::kClosed), "closed");
  EXPECT_EQ(BreakerStateName(BreakerState::kOpen), "open");
  EXPECT_EQ(BreakerStateName(BreakerState::kProbing), "probing");
}

}  // namespace
}  // namespace visa::vlm

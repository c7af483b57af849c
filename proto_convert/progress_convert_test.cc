// The workers' figures into visa.v1.Progress: every field reaches the message, the bank's counts
// already in it stay, and each endpoint is one EndpointFigures in order.
#include "proto_convert/progress_convert.h"

#include <gtest/gtest.h>

namespace visa::proto_convert {
namespace {

TEST(ProgressConvertTest, EveryFigureReachesTheMessageAndTheCountsStay) {
  WorkProgress w;
  w.rate_per_s = 12.5;
  w.eta_s = 8;
  w.paused = true;
  w.draining = true;
  w.storage_error = "RESOURCE_EXHAUSTED: disk full";
  w.answers_held = 3;
  EndpointProgress up;
  up.base_url = "http://127.0.0.1:8000/v1";
  up.in_flight = 4;
  up.max_in_flight = 64;
  up.requests = 10;
  up.successes = 9;
  up.failures = 1;
  up.retries = 2;
  up.mean_latency_ms = 140.5;
  EndpointProgress down;
  down.base_url = "http://127.0.0.1:8001/v1";
  down.healthy = false;
  down.last_error = "connection refused";
  w.endpoints = {up, down};

  v1::Progress p;
  p.set_pending(7);
  p.set_done(40);
  ToProto(w, &p);
  EXPECT_EQ(p.pending(), 7);
  EXPECT_EQ(p.done(), 40);
  EXPECT_DOUBLE_EQ(p.rate_per_s(), 12.5);
  EXPECT_DOUBLE_EQ(p.eta_s(), 8);
  EXPECT_TRUE(p.paused());
  EXPECT_TRUE(p.draining());
  EXPECT_EQ(p.storage_error(), "RESOURCE_EXHAUSTED: disk full");
  EXPECT_EQ(p.answers_held(), 3);
  ASSERT_EQ(p.endpoints_size(), 2);
  const v1::EndpointFigures& a = p.endpoints(0);
  EXPECT_EQ(a.base_url(), "http://127.0.0.1:8000/v1");
  EXPECT_EQ(a.in_flight(), 4);
  EXPECT_EQ(a.max_in_flight(), 64);
  EXPECT_EQ(a.requests(), 10);
  EXPECT_EQ(a.successes(), 9);
  EXPECT_EQ(a.failures(), 1);
  EXPECT_EQ(a.retries(), 2);
  EXPECT_DOUBLE_EQ(a.mean_latency_ms(), 140.5);
  EXPECT_TRUE(a.healthy());
  EXPECT_EQ(a.last_error(), "");
  EXPECT_EQ(p.endpoints(1).base_url(), "http://127.0.0.1:8001/v1");
  EXPECT_FALSE(p.endpoints(1).healthy());
  EXPECT_EQ(p.endpoints(1).last_error(), "connection refused");
}

TEST(ProgressConvertTest, NoWorkFiguresLeaveAnUnknownEta) {
  v1::Progress p;
  ToProto(WorkProgress{}, &p);
  EXPECT_DOUBLE_EQ(p.eta_s(), -1);
  EXPECT_FALSE(p.paused());
  EXPECT_EQ(p.endpoints_size(), 0);
}

}  // namespace
}  // namespace visa::proto_convert

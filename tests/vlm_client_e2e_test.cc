// The VLM client against the real simulator process, over real HTTP on loopback: every fault
// kind gives its outcome, nothing hangs past its timeout, in-flight limits hold (per the
// simulator's own log), the API key never appears in a log.
#include <gtest/gtest.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdlib>
#include <fstream>
#include <map>
#include <mutex>
#include <set>
#include <thread>
#include <utility>

#include "core/record_json.h"
#include "core/shard.h"
#include "sim/painted_crop.h"
#include "tests/tooling/sim_process.h"
#include "vlm/vlm_client.h"

namespace visa::vlm {
namespace {

using nlohmann::json;
using sim::CropSpec;
using sim::PaintCropJpeg;
using testing::SimProcess;
using Clock = std::chrono::steady_clock;

constexpr char kPrompt[] = "You are auditing one object crop. Answer with one JSON object.";

SimProcess StartSim(const std::vector<std::string>& args, uint64_t seed = 1) {
  return SimProcess::Start(VISA_SIM_BIN, args, seed);
}

// The base URL of a simulator that was started and killed: its port refuses connections.
std::string DeadUrl() {
  SimProcess dead = StartSim({});
  EXPECT_TRUE(dead.ok()) << dead.error();
  dead.child().Kill(SIGKILL);
  dead.child().Wait();
  return dead.base_url();
}

VlmClientOptions FastOptions(const SimProcess& sim, int limit = 4) {
  VlmClientOptions o;
  o.endpoints = {{sim.base_url(), limit}};
  o.seed = 11;
  o.connect_timeout_ms = 1000;
  o.request_timeout_ms = 3000;
  o.backoff_initial_ms = 20;
  o.backoff_max_ms = 200;
  o.jitter_seed = 5;
  return o;
}

std::unique_ptr<VlmClient> MustCreate(VlmClientOptions o) {
  StatusOr<std::unique_ptr<VlmClient>> c = VlmClient::Create(std::move(o));
  EXPECT_TRUE(c.ok()) << c.status().ToString();
  return c.ok() ? std::move(*c) : nullptr;
}

VlmRequest Crop(ObjectClass cls, uint64_t seed) {
  return {std::string(ObjectClassName(cls)) + "/" + std::to_string(seed),
          PaintCropJpeg({.cls = cls, .seed = seed}), kPrompt};
}

json InnerJson(const std::string& text) {
  size_t b = text.find('{'), e = text.rfind('}');
  if (b == std::string::npos || e == std::string::npos || e < b) return json();
  return json::parse(text.substr(b, e - b + 1), nullptr, false);
}

// The log lines of one image, in arrival order.
std::vector<json> LinesOf(const SimProcess& sim, const std::string& jpeg) {
  const std::string hash = Hex64(Fnv1a64(jpeg));
  std::vector<json> out;
  for (json& j : sim.Log()) {
    if (j["image_hash"] == hash) out.push_back(std::move(j));
  }
  return out;
}

// Collects async results.
class Collector {
 public:
  VlmClient::DoneCallback Callback() {
    return [this](VlmResult r) {
      std::lock_guard<std::mutex> lock(mu_);
      results_.push_back(std::move(r));
      cv_.notify_all();
    };
  }
  // Submits every request, stopping at the first refusal. Paint them all before: painting JPEGs
  // under a sanitizer outlasts the requests themselves, and the queue would drain as it filled.
  Status SubmitAll(VlmClient& client, std::vector<VlmRequest> requests) {
    for (VlmRequest& r : requests) {
      if (Status s = client.Submit(std::move(r), Callback()); !s.ok()) return s;
    }
    return Status::Ok();
  }
  std::vector<VlmResult> WaitFor(size_t n, std::chrono::seconds limit = std::chrono::seconds(30)) {
    std::unique_lock<std::mutex> lock(mu_);
    cv_.wait_for(lock, limit, [&] { return results_.size() >= n; });
    return results_;
  }

 private:
  std::mutex mu_;
  std::condition_variable cv_;
  std::vector<VlmResult> results_;
};

TEST(VlmClientE2E, AuditsCropsFromPixelsWithGreedyDecoding) {
  SimProcess sim = StartSim({});
  ASSERT_TRUE(sim.ok()) << sim.error();
  auto client = MustCreate(FastOptions(sim));
  ASSERT_NE(client, nullptr);
  for (ObjectClass cls : {ObjectClass::kBus, ObjectClass::kPedestrian, ObjectClass::kTrafficCone}) {
    VlmRequest req = Crop(cls, 3);
    const std::string jpeg = req.jpeg;
    VlmResult r = client->Call(std::move(req));
    ASSERT_TRUE(r.status.ok()) << r.status.ToString();
    EXPECT_EQ(r.key, std::string(ObjectClassName(cls)) + "/3");
    EXPECT_EQ(r.attempts, 1);
    EXPECT_EQ(r.http_status, 200);
    EXPECT_EQ(r.endpoint, sim.base_url());
    EXPECT_EQ(r.finish_reason, "stop");
    EXPECT_EQ(r.model, "Qwen/Qwen3-VL-8B-Instruct");
    EXPECT_GT(r.prompt_tokens, 0);
    EXPECT_GT(r.completion_tokens, 0);
    json answer = InnerJson(r.content);
    ASSERT_TRUE(answer.is_object()) << r.content;
    EXPECT_EQ(answer["nuScenes_class"], ObjectClassName(cls)) << r.content;
    std::vector<json> lines = LinesOf(sim, jpeg);  // the hash of the bytes we sent
    ASSERT_EQ(lines.size(), 1u);
    EXPECT_EQ(lines[0]["temperature"], 0.0);
    EXPECT_EQ(lines[0]["max_tokens"], 340);
    EXPECT_EQ(lines[0]["seed"], 11);
    EXPECT_EQ(lines[0]["response_format"], false);
    EXPECT_EQ(lines[0]["status"], 200);
  }
}

TEST(VlmClientE2E, HashAnswerModeAnswersWithoutDecodingTheImage) {
  // Bytes no decoder accepts: the decoding simulator rejects them, the hashing one answers, the
  // same answer for the same bytes, a valid audit whichever the bytes.
  const std::string not_an_image = "these bytes are not a JPEG";
  SimProcess decoding = StartSim({});
  ASSERT_TRUE(decoding.ok()) << decoding.error();
  auto d = MustCreate(FastOptions(decoding));
  ASSERT_NE(d, nullptr);
  EXPECT_EQ(d->Call({"k", not_an_image, kPrompt}).http_status, 400);

  SimProcess sim = StartSim({"--answer-mode", "hash"});
  ASSERT_TRUE(sim.ok()) << sim.error();
  auto client = MustCreate(FastOptions(sim));
  ASSERT_NE(client, nullptr);
  std::set<std::string> classes;
  std::string first;
  for (int i = 0; i < 40; ++i) {
    const std::string bytes = i == 39 ? not_an_image : not_an_image + std::to_string(i % 20);
    VlmResult r = client->Call({"k" + std::to_string(i), bytes, kPrompt});
    ASSERT_TRUE(r.status.ok()) << r.status.ToString();
    json answer = InnerJson(r.content);
    ASSERT_TRUE(answer.is_object()) << r.content;
    ASSERT_TRUE(ObjectClassFromName(answer["nuScenes_class"].get<std::string>()).has_value())
        << r.content;
    EXPECT_GE(answer["class_confidence"].get<double>(), 0.0);
    EXPECT_LE(answer["class_confidence"].get<double>(), 1.0);
    classes.insert(answer["nuScenes_class"].get<std::string>());
    if (i == 0) first = r.content;
    if (i == 20) {
      EXPECT_EQ(r.content, first) << "the same bytes, another answer";
    }
  }
  EXPECT_GE(classes.size(), 5u) << "hashed answers should spread over the classes";
  std::vector<json> lines = LinesOf(sim, not_an_image);
  ASSERT_EQ(lines.size(), 1u);
  EXPECT_EQ(lines[0]["status"], 200);
  EXPECT_EQ(sim.Log().size(), 40u);
}

TEST(VlmClientE2E, SendsTheJsonSchemaAsResponseFormat) {
  SimProcess sim = StartSim({});
  ASSERT_TRUE(sim.ok()) << sim.error();
  VlmClientOptions o = FastOptions(sim);
  o.json_schema = R"({"type":"object","required":["nuScenes_class"]})";
  auto client = MustCreate(o);
  ASSERT_NE(client, nullptr);
  ASSERT_TRUE(client->Call(Crop(ObjectClass::kCar, 1)).status.ok());
  ASSERT_EQ(sim.Log().size(), 1u);
  EXPECT_EQ(sim.Log()[0]["response_format"], true);
  o.json_schema = "{not json";
  EXPECT_EQ(VlmClient::Create(o).status().code(), StatusCode::kInvalidArgument);
}

struct TransientCase {
  const char* flag;
  const char* outcome;  // in the simulator log
};

class TransientFaults : public ::testing::TestWithParam<TransientCase> {};

TEST_P(TransientFaults, AreRetriedThenSucceed) {
  // Each image meets the fault on its first two arrivals, then is answered.
  SimProcess sim = StartSim({GetParam().flag, "1", "--max-faults-per-image", "2", "--stall-ms",
                             "1500", "--retry-after-s", "1"});
  ASSERT_TRUE(sim.ok()) << sim.error();
  VlmClientOptions o = FastOptions(sim);
  o.request_timeout_ms = 500;  // a stall is cut here
  o.max_attempts = 4;
  auto client = MustCreate(o);
  ASSERT_NE(client, nullptr);
  VlmRequest req = Crop(ObjectClass::kTruck, 2);
  const std::string jpeg = req.jpeg;
  const auto t0 = Clock::now();
  VlmResult r = client->Call(std::move(req));
  const double wall_ms = std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
  ASSERT_TRUE(r.status.ok()) << r.status.ToString();
  EXPECT_EQ(r.attempts, 3);
  EXPECT_EQ(InnerJson(r.content)["nuScenes_class"], "truck");
  // A stalled request is logged when the simulator ends it, after the client gave up on it.
  std::vector<json> lines = LinesOf(sim, jpeg);
  for (int i = 0; i < 300 && lines.size() < 3; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
    lines = LinesOf(sim, jpeg);
  }
  std::sort(lines.begin(), lines.end(),
            [](const json& a, const json& b) { return a["t_ms"] < b["t_ms"]; });
  ASSERT_EQ(lines.size(), 3u);
  EXPECT_EQ(lines[0]["outcome"], GetParam().outcome);
  EXPECT_EQ(lines[1]["outcome"], GetParam().outcome);
  EXPECT_EQ(lines[2]["outcome"], "ok");
  const std::string outcome = GetParam().outcome;
  if (outcome == "http_429") {
    // Retry-After: 1 honoured before each retry.
    EXPECT_GE(lines[1]["t_ms"].get<int64_t>() - lines[0]["t_ms"].get<int64_t>(), 990);
    EXPECT_GE(lines[2]["t_ms"].get<int64_t>() - lines[1]["t_ms"].get<int64_t>(), 990);
  }
  // Nothing hangs: two cut attempts at most 500 ms each, plus short backoffs (or 2 x 1 s).
  EXPECT_LT(wall_ms, outcome == "http_429" ? 4000 : 2500);
  ClientStats s = client->Stats();
  EXPECT_EQ(s.endpoints[0].failed_attempts, 2);
  EXPECT_EQ(s.endpoints[0].retried, 2);
  EXPECT_EQ(s.succeeded, 1);
}

INSTANTIATE_TEST_SUITE_P(EveryKind, TransientFaults,
                         ::testing::Values(TransientCase{"--rate-500", "http_500"},
                                           TransientCase{"--rate-503", "http_503"},
                                           TransientCase{"--rate-429", "http_429"},
                                           TransientCase{"--rate-drop", "drop"},
                                           TransientCase{"--rate-stall", "stall"}),
                         [](const auto& info) { return std::string(info.param.outcome); });

TEST(VlmClientE2E, GivesUpAfterMaxAttemptsWithTheLastReason) {
  SimProcess sim = StartSim({"--rate-503", "1"});
  ASSERT_TRUE(sim.ok()) << sim.error();
  VlmClientOptions o = FastOptions(sim);
  o.max_attempts = 3;
  o.breaker_failure_threshold = 100;
  auto client = MustCreate(o);
  ASSERT_NE(client, nullptr);
  VlmResult r = client->Call(Crop(ObjectClass::kCar, 1));
  EXPECT_EQ(r.status.code(), StatusCode::kUnavailable);
  EXPECT_FALSE(r.permanent);
  EXPECT_EQ(r.attempts, 3);
  EXPECT_EQ(r.http_status, 503);
  EXPECT_NE(r.status.message().find("gave up after 3 attempts"), std::string::npos);
  EXPECT_NE(r.server_message.find("engine is overloaded"), std::string::npos);
  EXPECT_EQ(sim.Log().size(), 3u);
}

TEST(VlmClientE2E, TimeoutsGiveUpWithinTheirBudget) {
  SimProcess sim = StartSim({"--rate-stall", "1", "--stall-ms", "20000"});
  ASSERT_TRUE(sim.ok()) << sim.error();
  VlmClientOptions o = FastOptions(sim);
  o.request_timeout_ms = 300;
  o.max_attempts = 2;
  auto client = MustCreate(o);
  ASSERT_NE(client, nullptr);
  const auto t0 = Clock::now();
  VlmResult r = client->Call(Crop(ObjectClass::kCar, 1));
  const double wall_ms = std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
  EXPECT_EQ(r.status.code(), StatusCode::kDeadlineExceeded);
  EXPECT_EQ(r.http_status, 0);
  EXPECT_EQ(r.attempts, 2);
  EXPECT_NE(r.status.message().find("timeout"), std::string::npos);
  EXPECT_LT(wall_ms, 2 * 300 + 500);
  EXPECT_GE(r.latency_ms, 290);
}

struct PermanentCase {
  std::vector<std::string> sim_args;
  StatusCode code;
  const char* message;  // part of the server's message
};

class PermanentFaults : public ::testing::TestWithParam<PermanentCase> {};

TEST_P(PermanentFaults, AreNotRetriedAndKeepTheServerMessage) {
  SimProcess sim = StartSim(GetParam().sim_args);
  ASSERT_TRUE(sim.ok()) << sim.error();
  VlmClientOptions o = FastOptions(sim);
  if (GetParam().code == StatusCode::kNotFound) {
    o.model = "some/other-model";
    o.check_models_at_start = false;
  }
  auto client = MustCreate(o);
  ASSERT_NE(client, nullptr);
  VlmResult r = client->Call(Crop(ObjectClass::kBus, 4));
  EXPECT_EQ(r.status.code(), GetParam().code) << r.status.ToString();
  EXPECT_TRUE(r.permanent);
  EXPECT_EQ(r.attempts, 1);
  EXPECT_NE(r.server_message.find(GetParam().message), std::string::npos) << r.server_message;
  EXPECT_NE(r.status.message().find(GetParam().message), std::string::npos);
  EXPECT_EQ(sim.Log().size(), 1u);
  EXPECT_EQ(client->Stats().failed_permanent, 1);
}

INSTANTIATE_TEST_SUITE_P(
    EveryKind, PermanentFaults,
    ::testing::Values(
        PermanentCase{{"--rate-400", "1"}, StatusCode::kInvalidArgument, "maximum context length"},
        PermanentCase{{"--rate-400", "1", "--error-shape", "old"},
                      StatusCode::kInvalidArgument,
                      "maximum context length"},
        PermanentCase{{}, StatusCode::kNotFound, "does not exist"}),
    [](const auto& info) {
      return std::string(info.param.code == StatusCode::kNotFound ? "unknown_model"
                         : info.param.sim_args.size() > 2         ? "bad_request_old_shape"
                                                                  : "bad_request");
    });

TEST(VlmClientE2E, ContentFaultsArriveAsAnswersForCanonicalization) {
  struct Case {
    const char* flag;
    std::function<void(const VlmResult&)> check;
  };
  const std::vector<Case> cases = {
      {"--rate-truncated",
       [](const VlmResult& r) {
         EXPECT_EQ(r.finish_reason, "length");
         EXPECT_EQ(r.completion_tokens, 340);
         EXPECT_TRUE(InnerJson(r.content).is_discarded() || InnerJson(r.content).is_null());
       }},
      {"--rate-invalid-json",
       [](const VlmResult& r) { EXPECT_TRUE(InnerJson(r.content).is_discarded()) << r.content; }},
      {"--rate-wrong-types",
       [](const VlmResult& r) {
         EXPECT_TRUE(InnerJson(r.content)["class_confidence"].is_string());
       }},
      {"--rate-unknown-class",
       [](const VlmResult& r) { EXPECT_EQ(InnerJson(r.content)["nuScenes_class"], "hovercraft"); }},
      {"--rate-out-of-range",
       [](const VlmResult& r) { EXPECT_GT(InnerJson(r.content)["class_confidence"], 1.0); }},
      {"--rate-missing-fields",
       [](const VlmResult& r) { EXPECT_FALSE(InnerJson(r.content).contains("attributes")); }},
  };
  for (const Case& c : cases) {
    SCOPED_TRACE(c.flag);
    SimProcess sim = StartSim({c.flag, "1"});
    ASSERT_TRUE(sim.ok()) << sim.error();
    auto client = MustCreate(FastOptions(sim));
    ASSERT_NE(client, nullptr);
    VlmResult r = client->Call(Crop(ObjectClass::kMotorcycle, 1));
    ASSERT_TRUE(r.status.ok()) << r.status.ToString();
    EXPECT_EQ(r.attempts, 1);  // a 200 is never retried: greedy decoding would say it again
    c.check(r);
  }
}

// A 200 answer of 32 MiB (sent chunked, as made) is read up to max_response_bytes and no
// further: oversized, permanent, one attempt, the first 4 KiB kept; the endpoint stays healthy.
TEST(VlmClientE2E, AnOversizedAnswerIsCutAtTheLimit) {
  SimProcess sim = StartSim({"--rate-oversized", "1", "--oversized-bytes", "33554432"});
  ASSERT_TRUE(sim.ok()) << sim.error();
  VlmClientOptions o = FastOptions(sim);
  o.max_response_bytes = 16 << 10;
  auto client = MustCreate(o);
  ASSERT_NE(client, nullptr);
  VlmResult r = client->Call(Crop(ObjectClass::kBus, 3));
  EXPECT_TRUE(r.oversized);
  EXPECT_TRUE(r.permanent);
  EXPECT_EQ(r.status.code(), StatusCode::kResourceExhausted);
  EXPECT_NE(r.status.message().find("longer than vlm.max_response_bytes (16384 bytes)"),
            std::string::npos)
      << r.status.ToString();
  EXPECT_NE(r.status.message().find(sim.base_url()), std::string::npos);
  EXPECT_EQ(r.attempts, 1);
  EXPECT_EQ(r.http_status, 200);
  EXPECT_EQ(r.content.size(), 4096u);
  EXPECT_EQ(r.content.rfind("{\"id\":\"chatcmpl-sim-", 0), 0u) << r.content.substr(0, 80);
  ClientStats st = client->Stats();
  EXPECT_EQ(st.endpoints[0].breaker, BreakerState::kClosed);
  EXPECT_EQ(st.failed_permanent, 1);
}

// Unreachable at start: Create fails, unless open_unreachable_at_start, when the endpoint starts
// with its breaker open (no capacity while it is the only one) and the others get the work.
TEST(VlmClientE2E, AnEndpointUnreachableAtStartCanStartOpen) {
  SimProcess good = StartSim({});
  ASSERT_TRUE(good.ok()) << good.error();
  const std::string dead = DeadUrl();
  VlmClientOptions o = FastOptions(good);
  o.endpoints = {{dead, 4}, {good.base_url(), 4}};
  EXPECT_EQ(VlmClient::Create(o).status().code(), StatusCode::kUnavailable);
  o.open_unreachable_at_start = true;
  auto client = MustCreate(o);
  ASSERT_NE(client, nullptr);
  EXPECT_TRUE(client->AnyEndpointHealthy());
  EXPECT_EQ(client->FreeCapacity(), 4);
  VlmResult r = client->Call(Crop(ObjectClass::kCar, 1));
  EXPECT_TRUE(r.status.ok()) << r.status.ToString();
  ClientStats st = client->Stats();
  EXPECT_NE(st.endpoints[0].breaker, BreakerState::kClosed);
  EXPECT_NE(st.endpoints[0].last_error.find("GET /models"), std::string::npos);
  // Alone, it leaves the client without capacity; a wrong model still fails Create.
  o.endpoints = {{dead, 4}};
  auto alone = MustCreate(o);
  ASSERT_NE(alone, nullptr);
  EXPECT_FALSE(alone->AnyEndpointHealthy());
  EXPECT_EQ(alone->FreeCapacity(), 0);
  SimProcess other = StartSim({"--model", "llava-hf/llava-1.5-7b-hf"});
  ASSERT_TRUE(other.ok());
  o.endpoints = {{other.base_url(), 4}};
  EXPECT_EQ(VlmClient::Create(o).status().code(), StatusCode::kFailedPrecondition);
}

TEST(VlmClientE2E, StartupNamesWhatTheEndpointServes) {
  SimProcess sim = StartSim({"--model", "llava-hf/llava-1.5-7b-hf"});
  ASSERT_TRUE(sim.ok()) << sim.error();
  StatusOr<std::unique_ptr<VlmClient>> c = VlmClient::Create(FastOptions(sim));
  ASSERT_FALSE(c.ok());
  EXPECT_EQ(c.status().code(), StatusCode::kFailedPrecondition);
  EXPECT_NE(c.status().message().find("llava-hf/llava-1.5-7b-hf"), std::string::npos);
  EXPECT_NE(c.status().message().find("Qwen/Qwen3-VL-8B-Instruct"), std::string::npos);
  EXPECT_NE(c.status().message().find(sim.base_url()), std::string::npos);

  sim.child().Kill(SIGKILL);
  sim.child().Wait();
  c = VlmClient::Create(FastOptions(sim));
  ASSERT_FALSE(c.ok());
  EXPECT_EQ(c.status().code(), StatusCode::kUnavailable);
  EXPECT_NE(c.status().message().find(sim.base_url()), std::string::npos);
}

TEST(VlmClientE2E, InFlightLimitHoldsAndConnectionsAreReused) {
  SimProcess sim = StartSim({"--latency-ms", "20"});
  ASSERT_TRUE(sim.ok()) << sim.error();
  auto client = MustCreate(FastOptions(sim, /*limit=*/4));
  ASSERT_NE(client, nullptr);
  EXPECT_EQ(client->FreeCapacity(), 4);
  Collector col;
  constexpr int kN = 60;
  std::vector<VlmRequest> requests;
  for (int i = 0; i < kN; ++i) {
    requests.push_back(Crop(ObjectClassAt(i % 10), static_cast<uint64_t>(i)));
  }
  ASSERT_TRUE(col.SubmitAll(*client, std::move(requests)).ok());
  EXPECT_EQ(client->FreeCapacity(), 0);
  std::vector<VlmResult> results = col.WaitFor(kN);
  ASSERT_EQ(results.size(), static_cast<size_t>(kN));
  for (const VlmResult& r : results) EXPECT_TRUE(r.status.ok()) << r.status.ToString();
  EXPECT_EQ(client->FreeCapacity(), 4);
  EXPECT_EQ(client->Outstanding(), 0);
  std::vector<json> log = sim.Log();
  ASSERT_EQ(log.size(), static_cast<size_t>(kN));
  int max_in_flight = 0;
  std::set<int> ports;
  for (const json& j : log) {
    max_in_flight = std::max(max_in_flight, j["in_flight"].get<int>());
    ports.insert(j["remote_port"].get<int>());
  }
  EXPECT_LE(max_in_flight, 4);
  EXPECT_EQ(max_in_flight, 4);  // and the limit is used
  EXPECT_LE(ports.size(), 6u) << "connections are not reused";
}

// Sends `n` crops at once to `sim` through a client of its own and waits for the answers.
// A simulator's first answers cost it a one-time start-up (about 40 ms in Release, 0.5 to 1 s
// under a sanitizer, against 15 ms per answer after): in a run shorter than that, an endpoint
// still starting while the other is warm gets almost nothing, whatever the client does.
void WarmUp(const SimProcess& sim, int n) {
  auto client = MustCreate(FastOptions(sim, n));
  ASSERT_NE(client, nullptr);
  Collector col;
  std::vector<VlmRequest> requests;
  for (int i = 0; i < n; ++i) requests.push_back(Crop(ObjectClass::kBus, 1000u + i));
  ASSERT_TRUE(col.SubmitAll(*client, std::move(requests)).ok());
  ASSERT_EQ(col.WaitFor(n).size(), static_cast<size_t>(n));
}

// A client of the two endpoints `a` and `b` (in that order) with in-flight limits `limit_a` and
// `limit_b`; with `warm_up`, each simulator first answers as many requests as its limit (see
// WarmUp), so that shares measure the client's choice, not which process started faster.
std::unique_ptr<VlmClient> TwoEndpointClient(const SimProcess& a, int limit_a, const SimProcess& b,
                                             int limit_b, bool warm_up,
                                             int request_timeout_ms = 3000) {
  if (warm_up) {
    WarmUp(a, limit_a);
    WarmUp(b, limit_b);
  }
  VlmClientOptions o = FastOptions(a);
  o.endpoints = {{a.base_url(), limit_a}, {b.base_url(), limit_b}};
  o.request_timeout_ms = request_timeout_ms;
  return MustCreate(o);
}

TEST(VlmClientE2E, EndpointsShareWorkByLeastInFlight) {
  SimProcess a = StartSim({"--latency-ms", "15"});
  SimProcess b = StartSim({"--latency-ms", "15"});
  ASSERT_TRUE(a.ok() && b.ok());
  auto client = TwoEndpointClient(a, 3, b, 2, /*warm_up=*/true);
  ASSERT_NE(client, nullptr);
  EXPECT_EQ(client->FreeCapacity(), 5);
  Collector col;
  constexpr int kN = 80;
  std::vector<VlmRequest> requests;
  for (int i = 0; i < kN; ++i)
    requests.push_back(Crop(ObjectClass::kCar, static_cast<uint64_t>(i)));
  ASSERT_TRUE(col.SubmitAll(*client, std::move(requests)).ok());
  std::vector<VlmResult> results = col.WaitFor(kN);
  std::map<std::string, int> by_endpoint;
  for (const VlmResult& r : results) {
    EXPECT_TRUE(r.status.ok());
    ++by_endpoint[r.endpoint];
  }
  EXPECT_GE(by_endpoint[a.base_url()], 30);
  EXPECT_GE(by_endpoint[b.base_url()], 20);
  auto max_in_flight = [](const SimProcess& s) {
    int m = 0;
    for (const json& j : s.Log()) m = std::max(m, j["in_flight"].get<int>());
    return m;
  };
  EXPECT_LE(max_in_flight(a), 3);
  EXPECT_LE(max_in_flight(b), 2);
  ClientStats s = client->Stats();
  ASSERT_EQ(s.endpoints.size(), 2u);
  EXPECT_EQ(s.endpoints[0].succeeded + s.endpoints[1].succeeded, kN);
  EXPECT_GT(s.endpoints[0].p50_latency_ms, 10);
}

// The choice itself: with unequal in-flight counts the next request goes to the endpoint with
// fewer. Endpoint 0 holds its answers for a minute, endpoint 1 answers in a second: four
// requests at once go 0, 1, 0, 1 (fewest in flight, ties to the one after the last picked);
// once 1's two are answered, 0 has two in flight and 1 none, so the next two both go to 1.
TEST(VlmClientE2E, TheNextRequestGoesToTheEndpointWithFewestInFlight) {
  SimProcess held = StartSim({"--latency-ms", "60000"});
  SimProcess quick = StartSim({"--latency-ms", "1000"});
  ASSERT_TRUE(held.ok() && quick.ok());
  Collector col;  // outlives the client, whose shutdown answers what is still in flight
  // Nothing on endpoint 0 times out (and goes elsewhere).
  auto client = TwoEndpointClient(held, 4, quick, 4, /*warm_up=*/false, 120000);
  ASSERT_NE(client, nullptr);
  auto in_flight = [&] {
    ClientStats s = client->Stats();
    return std::make_pair(s.endpoints[0].in_flight, s.endpoints[1].in_flight);
  };
  std::vector<VlmRequest> first, second;
  for (int i = 0; i < 4; ++i) first.push_back(Crop(ObjectClass::kCar, 300u + i));
  for (int i = 0; i < 2; ++i) second.push_back(Crop(ObjectClass::kCar, 400u + i));
  ASSERT_TRUE(col.SubmitAll(*client, std::move(first)).ok());
  std::vector<VlmResult> results = col.WaitFor(2, std::chrono::seconds(30));
  ASSERT_EQ(results.size(), 2u) << "endpoint 1 got none of the first four";
  for (const VlmResult& r : results) EXPECT_EQ(r.endpoint, quick.base_url());
  for (int i = 0; i < 500 && in_flight() != std::make_pair(2, 0); ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  ASSERT_EQ(in_flight(), std::make_pair(2, 0));
  ASSERT_TRUE(col.SubmitAll(*client, std::move(second)).ok());
  results = col.WaitFor(4, std::chrono::seconds(30));
  ASSERT_EQ(results.size(), 4u) << "a request went to the endpoint with more in flight";
  for (size_t i = 2; i < 4; ++i) EXPECT_EQ(results[i].endpoint, quick.base_url());
  EXPECT_EQ(in_flight(), std::make_pair(2, 0));
  client->Shutdown(std::chrono::milliseconds(100));
}

// Below capacity (four requests outstanding at a time, eight allowed per endpoint), work goes
// where fewer are in flight, so a faster endpoint, emptying sooner, completes more requests, in
// proportion to its speed: with equal in-flight counts the shares would be 80 : 10 ms = 8 : 1.
// The slower endpoint is listed first: sending work where more are in flight would keep it all
// there.
TEST(VlmClientE2E, AFasterEndpointCompletesMoreInProportion) {
  SimProcess slow = StartSim({"--latency-ms", "80"});
  SimProcess fast = StartSim({"--latency-ms", "10"});
  ASSERT_TRUE(slow.ok() && fast.ok());
  Collector col;
  auto client = TwoEndpointClient(slow, 8, fast, 8, /*warm_up=*/true);
  ASSERT_NE(client, nullptr);
  constexpr size_t kN = 160, kOutstanding = 4;
  std::vector<VlmRequest> requests;
  for (size_t i = 0; i < kN; ++i) requests.push_back(Crop(ObjectClass::kTruck, 2000u + i));
  for (size_t i = 0; i < kN; ++i) {
    if (i >= kOutstanding) {
      ASSERT_GE(col.WaitFor(i + 1 - kOutstanding).size(), i + 1 - kOutstanding);
    }
    ASSERT_TRUE(client->Submit(std::move(requests[i]), col.Callback()).ok());
  }
  std::vector<VlmResult> results = col.WaitFor(kN);
  ASSERT_EQ(results.size(), kN);
  std::map<std::string, int> by_endpoint;
  for (const VlmResult& r : results) {
    EXPECT_TRUE(r.status.ok()) << r.status.ToString();
    ++by_endpoint[r.endpoint];
  }
  const int n_slow = by_endpoint[slow.base_url()], n_fast = by_endpoint[fast.base_url()];
  EXPECT_GE(n_slow, 1) << "the slower endpoint got no work";
  EXPECT_GE(n_fast, 2 * n_slow) << "slow " << n_slow << ", fast " << n_fast;
  // In proportion to the latencies measured (overheads included), with a wide margin.
  ClientStats s = client->Stats();
  ASSERT_GT(s.endpoints[1].p50_latency_ms, 0);
  const double speed_ratio = s.endpoints[0].p50_latency_ms / s.endpoints[1].p50_latency_ms;
  EXPECT_GE(n_fast, 0.25 * speed_ratio * n_slow)
      << "slow " << n_slow << ", fast " << n_fast << ", latency ratio " << speed_ratio;
}

TEST(VlmClientE2E, CircuitBreakerPausesAFailingEndpointAndProbesIt) {
  SimProcess good = StartSim({"--latency-ms", "10"});
  SimProcess bad = StartSim({"--rate-503", "1"});
  ASSERT_TRUE(good.ok() && bad.ok());
  VlmClientOptions o = FastOptions(good);
  o.endpoints = {{good.base_url(), 2}, {bad.base_url(), 2}};
  o.breaker_failure_threshold = 3;
  o.breaker_open_ms = 150;
  o.max_attempts = 6;
  std::mutex log_mu;
  std::vector<std::string> lines;
  o.log = [&](std::string_view l) {
    std::lock_guard<std::mutex> lock(log_mu);
    lines.emplace_back(l);
  };
  auto client = MustCreate(o);
  ASSERT_NE(client, nullptr);
  Collector col;
  constexpr int kN = 60;
  std::vector<VlmRequest> requests;
  for (int i = 0; i < kN; ++i)
    requests.push_back(Crop(ObjectClass::kBus, static_cast<uint64_t>(i)));
  ASSERT_TRUE(col.SubmitAll(*client, std::move(requests)).ok());
  std::vector<VlmResult> results = col.WaitFor(kN);
  for (const VlmResult& r : results) {
    EXPECT_TRUE(r.status.ok()) << r.status.ToString();
    EXPECT_EQ(r.endpoint, good.base_url());
  }
  ClientStats s = client->Stats();
  EXPECT_GE(s.endpoints[1].breaker_opens, 1);
  EXPECT_EQ(s.endpoints[1].succeeded, 0);
  // Paused: far fewer chat requests reached the bad endpoint than the 60 crops.
  EXPECT_LT(bad.Log().size(), 25u);
  // Probed with GET /v1/models before getting work again.
  int probes = 0;
  for (const json& j : bad.Log(false)) probes += j["path"] == "/v1/models";
  EXPECT_GE(probes, 2);  // the start-up check and at least one probe
  std::lock_guard<std::mutex> lock(log_mu);
  bool opened = false;
  for (const std::string& l : lines) opened |= l.find("circuit breaker open") != std::string::npos;
  EXPECT_TRUE(opened);
}

TEST(VlmClientE2E, ADeadEndpointIsRoutedAround) {
  SimProcess good = StartSim({});
  ASSERT_TRUE(good.ok()) << good.error();
  VlmClientOptions o = FastOptions(good);
  o.endpoints = {{DeadUrl(), 4}, {good.base_url(), 4}};
  o.check_models_at_start = false;
  o.breaker_failure_threshold = 2;
  auto client = MustCreate(o);
  ASSERT_NE(client, nullptr);
  Collector col;
  for (int i = 0; i < 30; ++i) {
    ASSERT_TRUE(
        client->Submit(Crop(ObjectClass::kCar, static_cast<uint64_t>(i)), col.Callback()).ok());
  }
  std::vector<VlmResult> results = col.WaitFor(30);
  ASSERT_EQ(results.size(), 30u);
  for (const VlmResult& r : results) EXPECT_TRUE(r.status.ok()) << r.status.ToString();
  ClientStats s = client->Stats();
  EXPECT_NE(s.endpoints[0].breaker, BreakerState::kClosed);
  EXPECT_NE(s.endpoints[0].last_error.find("transport error"), std::string::npos);
}

TEST(VlmClientE2E, OverloadRejectionsAreRetriedAndQueueingNeedsNone) {
  SimProcess reject =
      StartSim({"--max-concurrency", "2", "--overload", "reject", "--latency-ms", "20"});
  SimProcess queue =
      StartSim({"--max-concurrency", "2", "--overload", "queue", "--latency-ms", "20"});
  ASSERT_TRUE(reject.ok() && queue.ok());
  for (SimProcess* sim : {&reject, &queue}) {
    VlmClientOptions o = FastOptions(*sim, 6);
    o.max_attempts = 10;
    o.breaker_failure_threshold = 1000;
    auto client = MustCreate(o);
    ASSERT_NE(client, nullptr);
    Collector col;
    for (int i = 0; i < 30; ++i) {
      ASSERT_TRUE(
          client->Submit(Crop(ObjectClass::kBicycle, static_cast<uint64_t>(i)), col.Callback())
              .ok());
    }
    for (const VlmResult& r : col.WaitFor(30)) EXPECT_TRUE(r.status.ok()) << r.status.ToString();
    int rejected = 0;
    for (const json& j : sim->Log()) rejected += j["outcome"] == "overload_503";
    if (sim == &reject) {
      EXPECT_GT(rejected, 0);
    } else {
      EXPECT_EQ(rejected, 0);
    }
  }
}

TEST(VlmClientE2E, ApiKeyIsSentButNeverLogged) {
  const std::string dir = testing::MakeTempDir("visa_vlm_key");
  const std::string secret = "sk-visa-test-5ecr3t-value";
  {
    std::ofstream(dir + "/key") << secret << "\n";
    std::ofstream(dir + "/wrong") << "sk-wrong-key-0000\n";
  }
  SimProcess sim = StartSim({"--api-key-file", dir + "/key", "--rate-503", "0.5"});
  ASSERT_TRUE(sim.ok()) << sim.error();
  std::vector<std::string> lines;
  std::vector<std::string> messages;
  {
    VlmClientOptions o = FastOptions(sim);
    o.api_key_file = dir + "/key";
    o.breaker_failure_threshold = 1;  // log lines for sure
    o.breaker_open_ms = 10;
    o.max_attempts = 8;
    o.log = [&](std::string_view l) { lines.emplace_back(l); };
    auto client = MustCreate(o);
    ASSERT_NE(client, nullptr);
    for (int i = 0; i < 8; ++i) {
      VlmResult r = client->Call(Crop(ObjectClass::kBarrier, static_cast<uint64_t>(i)));
      EXPECT_TRUE(r.status.ok()) << r.status.ToString();
      messages.push_back(r.status.message() + r.server_message);
    }
    client->Shutdown(std::chrono::seconds(1));
    for (const auto& e : client->Stats().endpoints) messages.push_back(e.last_error);
  }
  for (const json& j : sim.Log(false)) EXPECT_EQ(j["auth"], "ok") << j.dump();
  // The same key from an environment variable.
  ::setenv("VISA_E2E_VLM_KEY", secret.c_str(), 1);
  VlmClientOptions env = FastOptions(sim);
  env.api_key_env = "VISA_E2E_VLM_KEY";
  EXPECT_TRUE(VlmClient::Create(env).ok());
  // A wrong key fails at start, naming the cause, not the key.
  VlmClientOptions wrong = FastOptions(sim);
  wrong.api_key_file = dir + "/wrong";
  StatusOr<std::unique_ptr<VlmClient>> bad = VlmClient::Create(wrong);
  ASSERT_FALSE(bad.ok());
  EXPECT_EQ(bad.status().code(), StatusCode::kUnauthenticated);
  EXPECT_NE(bad.status().message().find("API key"), std::string::npos);
  EXPECT_EQ(bad.status().message().find("sk-wrong"), std::string::npos);
  // Nowhere: simulator log, simulator stderr, client log lines, results, stats.
  EXPECT_FALSE(lines.empty());
  EXPECT_EQ(testing::ReadFile(sim.log_path()).find(secret), std::string::npos);
  EXPECT_EQ(testing::ReadFile(sim.stderr_path()).find(secret), std::string::npos);
  for (const std::string& l : lines) EXPECT_EQ(l.find(secret), std::string::npos) << l;
  for (const std::string& m : messages) EXPECT_EQ(m.find(secret), std::string::npos) << m;
}

TEST(VlmClientE2E, ShutdownCancelsWithinItsDeadline) {
  SimProcess sim = StartSim({"--latency-ms", "20000"});
  ASSERT_TRUE(sim.ok()) << sim.error();
  auto client = MustCreate(FastOptions(sim, 3));
  ASSERT_NE(client, nullptr);
  Collector col;
  for (int i = 0; i < 10; ++i) {
    ASSERT_TRUE(
        client->Submit(Crop(ObjectClass::kTrailer, static_cast<uint64_t>(i)), col.Callback()).ok());
  }
  for (int i = 0; i < 500 && client->Stats().endpoints[0].in_flight < 3; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  ASSERT_EQ(client->Stats().endpoints[0].in_flight, 3);
  const auto t0 = Clock::now();
  client->Shutdown(std::chrono::milliseconds(300));
  const double ms = std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
  EXPECT_LT(ms, 1500);
  EXPECT_GE(ms, 250);
  std::vector<VlmResult> results = col.WaitFor(10, std::chrono::seconds(1));
  ASSERT_EQ(results.size(), 10u);
  int in_flight = 0;
  for (const VlmResult& r : results) {
    EXPECT_EQ(r.status.code(), StatusCode::kCancelled);
    in_flight += r.attempts == 1;
  }
  EXPECT_EQ(in_flight, 3);
  EXPECT_EQ(client->Submit(Crop(ObjectClass::kCar, 1), col.Callback()).code(),
            StatusCode::kFailedPrecondition);
  EXPECT_EQ(client->Stats().cancelled, 10);
}

TEST(VlmClientE2E, ShutdownLetsInFlightWorkFinish) {
  SimProcess sim = StartSim({"--latency-ms", "150"});
  ASSERT_TRUE(sim.ok()) << sim.error();
  auto client = MustCreate(FastOptions(sim, 2));
  ASSERT_NE(client, nullptr);
  Collector col;
  for (int i = 0; i < 6; ++i) {
    ASSERT_TRUE(
        client->Submit(Crop(ObjectClass::kCar, static_cast<uint64_t>(i)), col.Callback()).ok());
  }
  std::this_thread::sleep_for(std::chrono::milliseconds(50));
  client->Shutdown(std::chrono::seconds(5));
  std::vector<VlmResult> results = col.WaitFor(6, std::chrono::seconds(1));
  ASSERT_EQ(results.size(), 6u);
  int ok = 0, cancelled = 0;
  for (const VlmResult& r : results) {
    ok += r.status.ok();
    cancelled += r.status.code() == StatusCode::kCancelled && r.attempts == 0;
  }
  EXPECT_EQ(ok, 2);
  EXPECT_EQ(cancelled, 4);
}

TEST(VlmClientE2E, RejectsBadRequestsAndOptions) {
  SimProcess sim = StartSim({});
  ASSERT_TRUE(sim.ok()) << sim.error();
  auto client = MustCreate(FastOptions(sim));
  ASSERT_NE(client, nullptr);
  Collector col;
  EXPECT_EQ(client->Submit({"k", "", kPrompt}, col.Callback()).code(),
            StatusCode::kInvalidArgument);
  EXPECT_EQ(client->Submit({"k", "jpeg", ""}, col.Callback()).code(), StatusCode::kInvalidArgument);
  // Bytes that are no image: the endpoint says so (400), the client keeps its message.
  VlmResult r = client->Call({"k", "not a jpeg", kPrompt});
  EXPECT_EQ(r.status.code(), StatusCode::kInvalidArgument);
  EXPECT_NE(r.server_message.find("could not be decoded"), std::string::npos);
  VlmClientOptions o;
  EXPECT_EQ(VlmClient::Create(o).status().code(), StatusCode::kInvalidArgument);
  o.endpoints = {{"ftp://x/v1", 1}};
  EXPECT_NE(VlmClient::Create(o).status().message().find("http://"), std::string::npos);
  o.endpoints = {{sim.base_url(), 0}};
  EXPECT_NE(VlmClient::Create(o).status().message().find("max_in_flight"), std::string::npos);
}

}  // namespace
}  // namespace visa::vlm

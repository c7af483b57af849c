// The whole pipeline with real processes: `visa serve` against the VLM simulator, crops from a
// manifest streamed by `visa submit`, audits read back over gRPC; then the same crops again,
// a SIGKILL mid-run with a restart, a SIGTERM drain, pause/resume and retry-failed.
#include <gtest/gtest.h>
#include <signal.h>

#include <filesystem>
#include <set>
#include <thread>

#include "core/prompt.h"
#include "storage/bank.h"
#include "tests/service_harness.h"
#include "tests/tooling/sim_process.h"

namespace visa::testing {
namespace {

using Clock = std::chrono::steady_clock;

// Waits until nothing is pending or leased (and at least `total` crops are known).
v1::Progress WaitUntilDone(client::AuditClient* c, int64_t total,
                           std::chrono::seconds timeout = std::chrono::seconds(60)) {
  v1::Progress last;
  auto until = Clock::now() + timeout;
  while (Clock::now() < until) {
    StatusOr<v1::Progress> p = c->GetProgress();
    if (p.ok()) {
      last = *p;
      if (p->total() >= total && p->pending() == 0 && p->leased() == 0) return last;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  ADD_FAILURE() << "not done in time: pending=" << last.pending() << " leased=" << last.leased()
                << " done=" << last.done() << " failed=" << last.failed();
  return last;
}

std::vector<std::string> KeysOf(const std::vector<CropRecord>& crops) {
  std::vector<std::string> keys;
  for (const CropRecord& c : crops) keys.push_back(c.audit_key);
  return keys;
}

RunResult Submit(const ServerProcess& s, const std::string& dir) {
  return RunProcess({VISA_BIN, "submit", "--server", s.address(), "--token-file",
                     dir + "/writer.tokens", "--manifest", dir + "/manifest.jsonl", "--chunk",
                     "50"});
}

std::vector<std::string> ServeArgs(const SimProcess& sim, int in_flight) {
  return {"--vlm-endpoints",     sim.base_url(),
          "--vlm-max-in-flight", std::to_string(in_flight),
          "--bank-shards",       "3",
          "--workers-drain-s",   "10"};
}

TEST(ServicePipelineTest, EveryCropEndsWithAnAuditAndSubmittingTwiceChangesNothing) {
  std::string dir = MakeTempDir("pipeline");
  std::vector<CropRecord> crops = WriteCropDataset(dir, 120);
  SimProcess sim = SimProcess::Start(VISA_SIM_BIN, {}, 11);
  ASSERT_TRUE(sim.ok()) << sim.error();
  ServerProcess s = ServerProcess::Start(dir, ServeArgs(sim, 8));
  ASSERT_GT(s.port(), 0);

  RunResult sub = Submit(s, dir);
  ASSERT_EQ(sub.exit_code, 0) << sub.err;
  EXPECT_NE(sub.err.find("120 crops sent: 120 accepted, 0 already known, 0 rejected"),
            std::string::npos)
      << sub.err;

  auto reader = s.Client(TestRole::kReader);
  v1::Progress p = WaitUntilDone(reader.get(), 120);
  EXPECT_EQ(p.done(), 120);
  EXPECT_EQ(p.failed(), 0);
  ASSERT_EQ(p.endpoints_size(), 1);
  EXPECT_EQ(p.endpoints(0).successes(), 120);

  StatusOr<client::AuditBatch> b = reader->BatchGetAudits(KeysOf(crops));
  ASSERT_TRUE(b.ok()) << b.status().ToString();
  EXPECT_TRUE(b->missing.empty());
  ASSERT_EQ(b->found.size(), crops.size());
  int agree = 0;
  for (size_t i = 0; i < crops.size(); ++i) {
    const AuditRecord& a = b->found[i];
    EXPECT_EQ(a.crop, crops[i]) << "the stored crop record is the submitted one";
    EXPECT_NE(a.status, AuditStatus::kFailed);
    EXPECT_FALSE(a.raw_response.empty());
    EXPECT_EQ(a.prompt_version, AuditPrompt::Get().version);
    EXPECT_EQ(a.endpoint, sim.base_url());
    EXPECT_GE(a.completed_unix_ms, a.created_unix_ms);
    agree += a.audit.cls == crops[i].annotation_class;
  }
  // The simulator sees only pixels; the painted colours carry the class.
  EXPECT_GT(agree, 100) << "of 120";

  // The simulator was asked once per crop.
  std::vector<nlohmann::json> log = sim.Log();
  EXPECT_EQ(log.size(), 120u);
  std::set<std::string> hashes;
  for (const auto& line : log) hashes.insert(line["image_hash"].get<std::string>());
  EXPECT_EQ(hashes.size(), 120u);

  // Again: nothing accepted, nothing sent, nothing changed.
  RunResult again = Submit(s, dir);
  ASSERT_EQ(again.exit_code, 0) << again.err;
  EXPECT_NE(again.err.find("0 accepted, 120 already known"), std::string::npos) << again.err;
  std::this_thread::sleep_for(std::chrono::milliseconds(500));
  EXPECT_EQ(sim.Log().size(), 120u);
  StatusOr<client::AuditBatch> b2 = reader->BatchGetAudits(KeysOf(crops));
  ASSERT_TRUE(b2.ok());
  EXPECT_EQ(b2->found, b->found);

  // `visa progress` on a finished queue prints the figures and exits 0.
  RunResult prog = RunProcess(
      {VISA_BIN, "progress", "--server", s.address(), "--token-file", dir + "/reader.tokens"});
  EXPECT_EQ(prog.exit_code, 0) << prog.err;
  EXPECT_NE(prog.out.find("pending=0 leased=0 done=120 failed=0 total=120"), std::string::npos)
      << prog.out;
  std::filesystem::remove_all(dir);
}

TEST(ServicePipelineTest, SigkillMidRunThenRestartLosesNothingAndResendsNoDoneCrop) {
  std::string dir = MakeTempDir("pipeline_kill");
  constexpr int kN = 240;
  std::vector<CropRecord> crops = WriteCropDataset(dir, kN, 5);
  SimProcess sim = SimProcess::Start(VISA_SIM_BIN, {"--latency-ms", "100"}, 12);
  ASSERT_TRUE(sim.ok()) << sim.error();
  ServerProcess s = ServerProcess::Start(dir, ServeArgs(sim, 8));
  ASSERT_EQ(Submit(s, dir).exit_code, 0);

  auto reader = s.Client(TestRole::kReader);
  auto until = Clock::now() + std::chrono::seconds(30);
  int64_t done_seen = 0;
  while (Clock::now() < until) {
    StatusOr<v1::Progress> p = reader->GetProgress();
    if (p.ok()) done_seen = p->done();
    if (done_seen >= kN / 3) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  ASSERT_GE(done_seen, kN / 3);
  ASSERT_LT(done_seen, kN) << "the run finished before the kill; make it slower";
  s.child().Kill(SIGKILL);
  EXPECT_EQ(s.child().Wait(), -SIGKILL);

  // What the bank holds as done at the moment of the kill.
  std::set<std::string> done_hashes;
  int64_t leased_at_kill = 0;
  {
    storage::BankOptions o;
    o.read_only = true;
    auto bank = storage::Bank::Open(dir + "/bank", o);
    ASSERT_TRUE(bank.ok()) << bank.status().ToString();
    leased_at_kill = (*bank)->CountsByState()->leased;
    ASSERT_TRUE((*bank)
                    ->ForEachAudit({},
                                   [&](const AuditRecord& r) {
                                     done_hashes.insert(r.crop.image_hash);
                                     return Status::Ok();
                                   })
                    .ok());
  }
  EXPECT_GE(static_cast<int64_t>(done_hashes.size()), done_seen);
  EXPECT_GT(leased_at_kill, 0) << "nothing was in flight at the kill";
  size_t log_before = sim.Log().size();

  // Restart on the same bank: the leases of the killed process run again.
  ServerProcess s2 = ServerProcess::Start(dir, ServeArgs(sim, 8));
  auto reader2 = s2.Client(TestRole::kReader);
  v1::Progress p = WaitUntilDone(reader2.get(), kN);
  EXPECT_EQ(p.done(), kN);
  EXPECT_EQ(p.failed(), 0);
  StatusOr<client::AuditBatch> b = reader2->BatchGetAudits(KeysOf(crops));
  ASSERT_TRUE(b.ok());
  EXPECT_TRUE(b->missing.empty()) << b->missing.size() << " crops lost";

  std::vector<nlohmann::json> log = sim.Log();
  int resent_done = 0;
  std::set<std::string> after;
  for (size_t i = log_before; i < log.size(); ++i) {
    std::string h = log[i]["image_hash"];
    resent_done += done_hashes.count(h) > 0;
    after.insert(h);
  }
  EXPECT_EQ(resent_done, 0) << "done crops were sent to the endpoint again";
  EXPECT_EQ(after.size() + done_hashes.size(), static_cast<size_t>(kN));
  std::filesystem::remove_all(dir);
}

TEST(ServicePipelineTest, SigtermDrainsAndLeavesNothingLeased) {
  std::string dir = MakeTempDir("pipeline_term");
  constexpr int kN = 150;
  WriteCropDataset(dir, kN, 9);
  SimProcess sim = SimProcess::Start(VISA_SIM_BIN, {"--latency-ms", "40"}, 13);
  ASSERT_TRUE(sim.ok()) << sim.error();
  ServerProcess s = ServerProcess::Start(dir, ServeArgs(sim, 8));
  ASSERT_EQ(Submit(s, dir).exit_code, 0);
  auto reader = s.Client(TestRole::kReader);
  auto until = Clock::now() + std::chrono::seconds(30);
  while (Clock::now() < until) {
    StatusOr<v1::Progress> p = reader->GetProgress();
    if (p.ok() && p->done() >= 20) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  auto t0 = Clock::now();
  s.child().Kill(SIGTERM);
  EXPECT_EQ(s.child().Wait(), 0) << s.log();
  EXPECT_LT(Clock::now() - t0, std::chrono::seconds(12));
  EXPECT_NE(s.log().find("event=worker.drained"), std::string::npos) << s.log();

  storage::BankOptions o;
  o.read_only = true;
  auto bank = storage::Bank::Open(dir + "/bank", o);
  ASSERT_TRUE(bank.ok());
  StatusOr<storage::StateCounts> c = (*bank)->CountsByState();
  ASSERT_TRUE(c.ok());
  EXPECT_EQ(c->leased, 0) << "in-flight work was neither finished nor released";
  EXPECT_EQ(c->total(), kN);
  EXPECT_EQ(*(*bank)->CountAudits(), c->done);
  std::filesystem::remove_all(dir);
}

// An endpoint down at start used to stop `visa serve` from starting, queries included. Now: with
// one of two down it starts, serves queries and audits with the one that answers (the other
// is unhealthy in progress, with its reason); with none it still starts and serves queries,
// and says so (log, health "visa.workers" NOT_SERVING while "" stays SERVING, progress); when
// the endpoint comes up on its address, the breaker's probe finds it and the crops are audited.
TEST(ServicePipelineTest, EndpointsDownAtStartKeepQueriesUpAndAuditWithTheOthers) {
  SimProcess live = SimProcess::Start(VISA_SIM_BIN, {}, 21);
  SimProcess dead = SimProcess::Start(VISA_SIM_BIN, {}, 22);
  ASSERT_TRUE(live.ok() && dead.ok()) << live.error() << dead.error();
  const std::string dead_url = dead.base_url();
  const int dead_port = dead.port();
  dead.child().Kill(SIGKILL);
  dead.child().Wait();
  auto health = [](client::AuditClient* c, const std::string& service) {
    StatusOr<std::string> h = c->HealthCheck(service);
    return h.ok() ? *h : h.status().ToString();
  };
  {
    std::string dir = MakeTempDir("pipeline_one_down");
    WriteCropDataset(dir, 30, 6);
    ServerProcess s =
        ServerProcess::Start(dir, {"--vlm-endpoints", live.base_url() + "," + dead_url,
                                   "--vlm-connect-timeout-s", "1", "--workers-drain-s", "5"});
    ASSERT_GT(s.port(), 0) << "refused to start with one endpoint of two down";
    ASSERT_EQ(Submit(s, dir).exit_code, 0);
    auto reader = s.Client(TestRole::kReader);
    v1::Progress p = WaitUntilDone(reader.get(), 30);
    EXPECT_EQ(p.done(), 30);
    ASSERT_EQ(p.endpoints_size(), 2);
    EXPECT_TRUE(p.endpoints(0).healthy());
    EXPECT_EQ(p.endpoints(0).successes(), 30);
    EXPECT_FALSE(p.endpoints(1).healthy());
    EXPECT_NE(p.endpoints(1).last_error().find("GET /models"), std::string::npos)
        << p.endpoints(1).last_error();
    EXPECT_EQ(health(reader.get(), ""), "SERVING");
    EXPECT_EQ(health(reader.get(), "visa.workers"), "SERVING");
    EXPECT_NE(s.log().find("unreachable at start"), std::string::npos) << s.log();
    s.child().Kill(SIGTERM);
    EXPECT_EQ(s.child().Wait(), 0) << s.log();
    std::filesystem::remove_all(dir);
  }
  std::string dir = MakeTempDir("pipeline_all_down");
  WriteCropDataset(dir, 10, 7);
  ServerProcess s = ServerProcess::Start(
      dir, {"--vlm-endpoints", dead_url, "--vlm-connect-timeout-s", "1", "--workers-drain-s", "5"});
  ASSERT_GT(s.port(), 0) << "refused to start with its only endpoint down";
  ASSERT_EQ(Submit(s, dir).exit_code, 0);
  auto reader = s.Client(TestRole::kReader);
  StatusOr<v1::Progress> p = reader->GetProgress();
  ASSERT_TRUE(p.ok()) << p.status().ToString();
  EXPECT_EQ(p->pending(), 10);
  ASSERT_EQ(p->endpoints_size(), 1);
  EXPECT_FALSE(p->endpoints(0).healthy());
  EXPECT_FALSE(p->endpoints(0).last_error().empty());
  EXPECT_TRUE(reader->GetStats().ok());
  EXPECT_EQ(health(reader.get(), ""), "SERVING") << "queries are served";
  EXPECT_EQ(health(reader.get(), "visa.workers"), "NOT_SERVING");
  EXPECT_NE(s.log().find("event=worker.blocked"), std::string::npos) << s.log();
  // The endpoint comes up where it was configured: probed, then audited.
  SimProcess revived = SimProcess::Start(VISA_SIM_BIN, {"--port", std::to_string(dead_port)}, 23);
  ASSERT_TRUE(revived.ok()) << revived.error();
  v1::Progress done = WaitUntilDone(reader.get(), 10);
  EXPECT_EQ(done.done(), 10);
  EXPECT_EQ(health(reader.get(), "visa.workers"), "SERVING");
  EXPECT_NE(s.log().find("event=worker.unblocked"), std::string::npos) << s.log();
  s.child().Kill(SIGTERM);
  EXPECT_EQ(s.child().Wait(), 0) << s.log();
  std::filesystem::remove_all(dir);
}

// While SIGTERM's drain waits for the requests in flight, the server still answers, and says
// so: health NOT_SERVING (for "" and for visa.v1.AuditService), progress `draining`. Before
// the signal it was SERVING. The simulator's 3 s latency keeps the drain open long enough.
TEST(ServicePipelineTest, HealthSaysNotServingWhileDraining) {
  std::string dir = MakeTempDir("pipeline_health");
  WriteCropDataset(dir, 12, 4);
  SimProcess sim = SimProcess::Start(VISA_SIM_BIN, {"--latency-ms", "3000"}, 17);
  ASSERT_TRUE(sim.ok()) << sim.error();
  ServerProcess s = ServerProcess::Start(dir, ServeArgs(sim, 4));
  ASSERT_EQ(Submit(s, dir).exit_code, 0);
  auto reader = s.Client(TestRole::kReader);
  auto health = [&](const std::string& service) {
    StatusOr<std::string> h = reader->HealthCheck(service);
    return h.ok() ? *h : h.status().ToString();
  };
  EXPECT_EQ(health(""), "SERVING");
  auto until = Clock::now() + std::chrono::seconds(20);
  while (Clock::now() < until) {  // until requests are in flight
    StatusOr<v1::Progress> p = reader->GetProgress();
    if (p.ok() && p->leased() > 0) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  s.child().Kill(SIGTERM);
  bool not_serving = false, service_not_serving = false, draining = false;
  until = Clock::now() + std::chrono::seconds(10);
  while (Clock::now() < until && !(not_serving && service_not_serving && draining)) {
    not_serving = not_serving || health("") == "NOT_SERVING";
    service_not_serving = service_not_serving || health("visa.v1.AuditService") == "NOT_SERVING";
    StatusOr<v1::Progress> p = reader->GetProgress();
    draining = draining || (p.ok() && p->draining());
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  EXPECT_TRUE(not_serving) << s.log();
  EXPECT_TRUE(service_not_serving);
  EXPECT_TRUE(draining);
  EXPECT_EQ(s.child().Wait(), 0) << s.log();
  std::filesystem::remove_all(dir);
}

TEST(ServicePipelineTest, PauseResumeAndRetryFailed) {
  std::string dir = MakeTempDir("pipeline_admin");
  constexpr int kN = 40;
  std::vector<CropRecord> crops = WriteCropDataset(dir, kN, 21);
  // Every request fails with 400 (permanent) until the simulator is replaced.
  SimProcess bad = SimProcess::Start(VISA_SIM_BIN, {"--rate-400", "1"}, 14);
  ASSERT_TRUE(bad.ok()) << bad.error();
  ServerProcess s = ServerProcess::Start(dir, ServeArgs(bad, 4));
  auto admin = s.Client(TestRole::kAdmin);
  ASSERT_TRUE(admin->Pause().ok());
  ASSERT_EQ(Submit(s, dir).exit_code, 0);
  std::this_thread::sleep_for(std::chrono::milliseconds(400));
  StatusOr<v1::Progress> p = admin->GetProgress();
  ASSERT_TRUE(p.ok());
  EXPECT_TRUE(p->paused());
  EXPECT_EQ(p->pending(), kN) << "paused workers leased crops";
  EXPECT_TRUE(bad.Log().empty());
  ASSERT_TRUE(admin->Resume().ok());
  v1::Progress after = WaitUntilDone(admin.get(), kN);
  EXPECT_EQ(after.failed(), kN);
  EXPECT_EQ(after.done(), 0);
  EXPECT_EQ(bad.Log().size(), static_cast<size_t>(kN)) << "a 400 is not retried";
  // Each failed crop has its record: status failed, the endpoint's reason.
  StatusOr<client::AuditBatch> failures = admin->BatchGetAudits(KeysOf(crops));
  ASSERT_TRUE(failures.ok()) << failures.status().ToString();
  EXPECT_TRUE(failures->missing.empty());
  for (const AuditRecord& f : failures->found) {
    EXPECT_EQ(f.status, AuditStatus::kFailed) << f.key();
    EXPECT_NE(f.error.find("HTTP 400"), std::string::npos) << f.error;
    EXPECT_EQ(f.endpoint, bad.base_url());
  }

  // Restart against a healthy endpoint, RetryFailed: all of them get audits.
  s.child().Kill(SIGTERM);
  EXPECT_EQ(s.child().Wait(), 0);
  SimProcess good = SimProcess::Start(VISA_SIM_BIN, {}, 15);
  ASSERT_TRUE(good.ok());
  ServerProcess s2 = ServerProcess::Start(dir, ServeArgs(good, 4));
  auto admin2 = s2.Client(TestRole::kAdmin);
  StatusOr<int64_t> requeued = admin2->RetryFailed();
  ASSERT_TRUE(requeued.ok()) << requeued.status().ToString();
  EXPECT_EQ(*requeued, kN);
  v1::Progress fin = WaitUntilDone(admin2.get(), kN);
  EXPECT_EQ(fin.done(), kN);
  EXPECT_EQ(fin.failed(), 0);
  StatusOr<client::AuditBatch> audited = admin2->BatchGetAudits(KeysOf(crops));
  ASSERT_TRUE(audited.ok());
  for (const AuditRecord& a : audited->found) {
    EXPECT_NE(a.status, AuditStatus::kFailed) << "the failure record outlived the retry";
  }
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace visa::testing

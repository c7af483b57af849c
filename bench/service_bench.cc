// Benchmarks of the audit service, each figure printed beside its target:
//   1. BatchGetAudits of 64 keys under 8 concurrent clients (each its own channel) against a
//      real server over loopback: p50 and p99 latency, and audits/s.
//   2. End-to-end generation against the VLM simulator with no latency: crops/s from the first
//      lease to the last audit committed in the bank.
//
//   build/bench/service_bench [--audits 50000] [--seconds 5] [--crops 4000] [--sim PATH]
//                             [--json FILE]
//
// Both runs also print the CPU they used (this process: server and clients; and for the
// generation the simulator), since on a shared machine the wall-clock figures depend on what
// else runs. With 8 clients in a closed loop, latency and throughput are tied (Little's law:
// mean latency = 8 / calls per second), so p99 <= 2 ms needs at least 4,000 calls/s =
// 256,000 audits/s, i.e. at most 0.5 ms of CPU per 64-key call on 2 cores.
//
// Uses a temporary directory; the simulator binary is found beside this one unless --sim.
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <functional>
#include <mutex>
#include <random>
#include <thread>
#include <tuple>
#include <vector>

#include "audit/audit_worker.h"
#include "audit/log.h"
#include "bench/bench_crops.h"
#include "bench/cpu_time.h"
#include "bench/figures_json.h"
#include "cli/flags.h"
#include "client/audit_client.h"
#include "core/prompt.h"
#include "server/audit_server.h"
#include "sim/painted_crop.h"
#include "storage/bank.h"
#include "storage/sample_records.h"
#include "tests/service_harness.h"
#include "tests/tooling/sim_process.h"
#include "vlm/vlm_client.h"

namespace {

using namespace visa;
using Clock = std::chrono::steady_clock;

constexpr int kClients = 8, kKeys = 64;

// A closed loop of kClients clients, each with its own channel and thread, calling `call` for
// `seconds` (the first 50 calls of each are warm-up, not timed).
struct Loop {
  std::vector<double> latencies_ms;
  int64_t calls = 0;   // including warm-up
  int64_t audits = 0;  // records the timed calls returned
  double elapsed = 0, cpu_s = 0;
  Status status;

  bool ok(const char* what) const {
    if (!status.ok()) {
      std::fprintf(stderr, "%s failed: %s\n", what, status.ToString().c_str());
      return false;
    }
    // A window the warm-up calls used up measures nothing: say so rather than report an
    // empty percentile as a met target.
    if (latencies_ms.size() < 100) {
      std::fprintf(stderr,
                   "%s: only %zu calls measured after warm-up in %.1f s; run longer (--seconds)\n",
                   what, latencies_ms.size(), elapsed);
      return false;
    }
    return true;
  }
  double Percentile(double q) const { return testing::Percentile(latencies_ms, q); }
  double CpuMsPerCall() const {
    return 1000.0 * cpu_s / static_cast<double>(std::max<int64_t>(1, calls));
  }
};

using Call = std::function<StatusOr<int64_t>(client::AuditClient&, std::mt19937&)>;

Loop ClosedLoop(const std::string& server, double seconds, const Call& call) {
  std::vector<std::vector<double>> lat(kClients);
  std::atomic<int64_t> audits{0}, calls{0};
  std::mutex mu;
  Status failure;
  bench::CpuClock cpu;
  auto until = Clock::now() + std::chrono::duration<double>(seconds);
  std::vector<std::thread> threads;
  for (int t = 0; t < kClients; ++t) {
    threads.emplace_back([&, t] {
      client::ClientOptions o;
      o.server = server;
      o.token = testing::TokenOf(testing::TestRole::kReader);
      auto c = client::AuditClient::Connect(o);
      if (!c.ok()) {
        std::lock_guard lock(mu);
        failure = c.status();
        return;
      }
      std::mt19937 rng(t + 1);
      int warmup = 50;
      while (Clock::now() < until) {
        auto t0 = Clock::now();
        StatusOr<int64_t> got = call(**c, rng);
        double ms = std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
        if (!got.ok()) {
          std::lock_guard lock(mu);
          failure = got.status();
          return;
        }
        ++calls;
        if (warmup > 0) {
          --warmup;
          continue;
        }
        lat[t].push_back(ms);
        audits += *got;
      }
    });
  }
  auto t0 = Clock::now();
  for (auto& th : threads) th.join();
  Loop out;
  out.elapsed = std::chrono::duration<double>(Clock::now() - t0).count();
  out.cpu_s = cpu.SelfSeconds();
  out.calls = calls.load();
  out.audits = audits.load();
  out.status = failure;
  for (auto& v : lat) out.latencies_ms.insert(out.latencies_ms.end(), v.begin(), v.end());
  return out;
}

// Prints a loop's p50, p99 (target <= 2 ms) and audits/s (target >= 100,000/s) and records
// them as "<name>: p50 latency", "<name>: p99 latency" and "<name>: audits/s".
void ReportLatencyAndRate(const Loop& loop, const std::string& name, bench::Figures* fig) {
  const double p50 = loop.Percentile(0.50), p99 = loop.Percentile(0.99);
  const double rate = static_cast<double>(loop.audits) / loop.elapsed;
  std::printf("  p50 latency   %8.3f ms\n", p50);
  std::printf("  p99 latency   %8.3f ms   target <= 2 ms        %s\n", p99,
              p99 <= 2.0 ? "MET" : "MISSED");
  std::printf("  throughput    %8.0f audits/s   target >= 100,000/s   %s\n", rate,
              rate >= 100000 ? "MET" : "MISSED");
  fig->Add(name + ": p50 latency", p50, "ms");
  fig->Add(name + ": p99 latency", p99, "ms", 2.0, "<=");
  fig->Add(name + ": audits/s", rate, "audits/s", 100000, ">=");
}

int BenchBatchGet(const std::string& dir, int n_audits, double seconds, bool floors,
                  bench::Figures* fig) {
  storage::BankOptions bo;
  bo.create_shards = 4;
  auto bank = storage::Bank::Open(dir + "/bank-query", bo);
  if (!bank.ok()) return std::fprintf(stderr, "%s\n", bank.status().ToString().c_str()), 1;
  std::vector<CropRecord> crops = bench::BenchCrops(n_audits, 1);
  for (int i = 0; i < n_audits; i += 5000) {
    std::vector<AuditRecord> batch;
    for (int j = i; j < std::min(n_audits, i + 5000); ++j) {
      batch.push_back(storage::SampleAudit(crops[j], j));
    }
    if (Status s = (*bank)->CommitAudits(batch); !s.ok()) {
      return std::fprintf(stderr, "%s\n", s.ToString().c_str()), 1;
    }
  }
  server::TokenTable tokens;
  (void)tokens.Add(testing::TokenOf(testing::TestRole::kReader), server::Role::kReader);
  config::ServeConfig cfg;
  cfg.listen = "127.0.0.1:0";
  auto srv = server::AuditServer::Start(cfg, bank->get(), &tokens, nullptr);
  if (!srv.ok()) return std::fprintf(stderr, "%s\n", srv.status().ToString().c_str()), 1;

  const std::string server = "127.0.0.1:" + std::to_string((*srv)->port());
  // One BatchGetAudits of n random keys (all audited) in `view`: the records it returned.
  auto batch_get = [&crops](int n, v1::AuditView view) -> Call {
    return [&crops, n, view](client::AuditClient& c, std::mt19937& rng) -> StatusOr<int64_t> {
      std::vector<std::string> keys(n);
      for (auto& k : keys) k = crops[rng() % crops.size()].audit_key;
      v1::BatchGetAuditsResponse resp;
      Status s = c.BatchGetRaw(keys, &resp, view);
      if (!s.ok()) return s;
      if (resp.records_size() != n) return Status::Internal("records missing");
      return resp.records_size();
    };
  };
  // The first epoch: one client reads every audit once, 64 keys a call, in a random order.
  // A trainer asks for the same audits every epoch; from the second on they come from the
  // server's cache (server/audit_record_cache.h), which is what the loop below measures.
  {
    client::ClientOptions o;
    o.server = server;
    o.token = testing::TokenOf(testing::TestRole::kReader);
    auto c = client::AuditClient::Connect(o);
    if (!c.ok()) return std::fprintf(stderr, "%s\n", c.status().ToString().c_str()), 1;
    std::vector<size_t> order(crops.size());
    for (size_t i = 0; i < order.size(); ++i) order[i] = i;
    std::shuffle(order.begin(), order.end(), std::mt19937(99));
    std::vector<double> lat;
    bench::CpuClock cold_cpu;
    v1::BatchGetAuditsResponse resp;
    for (size_t i = 0; i < order.size(); i += kKeys) {
      std::vector<std::string> keys;
      for (size_t j = i; j < std::min(order.size(), i + kKeys); ++j) {
        keys.push_back(crops[order[j]].audit_key);
      }
      auto t0 = Clock::now();
      if (Status s = (*c)->BatchGetRaw(keys, &resp); !s.ok()) {
        return std::fprintf(stderr, "first epoch: %s\n", s.ToString().c_str()), 1;
      }
      lat.push_back(std::chrono::duration<double, std::milli>(Clock::now() - t0).count());
    }
    const double cold_cpu_ms = 1000.0 * cold_cpu.SelfSeconds() / static_cast<double>(lat.size());
    std::printf(
        "first epoch (1 client, every audit read from the bank once): %zu calls of 64 keys, "
        "p50 %.3f ms, CPU per call %.3f ms\n",
        lat.size(), testing::Percentile(lat, 0.5), cold_cpu_ms);
    fig->Add("BatchGetAudits 64 keys, first epoch (1 client, from the bank): p50 latency",
             testing::Percentile(lat, 0.5), "ms");
    fig->Add("BatchGetAudits 64 keys, first epoch: CPU per call", cold_cpu_ms, "ms");
  }
  // The headline figure: full records, 64 keys a call, later epochs (every record in the
  // cache).
  Loop batch = ClosedLoop(server, seconds, batch_get(kKeys, v1::AUDIT_VIEW_FULL));
  if (!batch.ok("BatchGetAudits")) return 1;
  std::printf(
      "BatchGetAudits, 64 keys, %d clients, %d audits in the bank, later epochs, %zu calls:\n",
      kClients, n_audits, batch.latencies_ms.size());
  ReportLatencyAndRate(batch, "BatchGetAudits 64 keys, 8 clients", fig);
  const double cpu_ms_per_call = batch.CpuMsPerCall();
  const double per_cpu = 64.0 * static_cast<double>(batch.calls) / batch.cpu_s;
  std::printf(
      "  CPU per call  %8.3f ms (server + client, this process) = %.0f audits per CPU-second\n"
      "                on 2 idle cores: at most %.0f audits/s, p99 <= 2 ms needs <= 0.5 ms  %s\n",
      cpu_ms_per_call, per_cpu, 2 * per_cpu, cpu_ms_per_call <= 0.5 ? "MET" : "MISSED");
  fig->Add("BatchGetAudits: CPU per call (server + client)", cpu_ms_per_call, "ms", 0.5, "<=");
  fig->Add("BatchGetAudits: audits per CPU-second", per_cpu, "audits/s", 50000, ">=");

  // The view the trainer asks for (fetch/grpc_audit_source.h): the same calls, a sixth of
  // the bytes.
  Loop slim = ClosedLoop(server, seconds, batch_get(kKeys, v1::AUDIT_VIEW_TRAINING));
  if (!slim.ok("BatchGetAudits, training view")) return 1;
  std::printf("BatchGetAudits in the training view (what the trainer fetches), %zu calls:\n",
              slim.latencies_ms.size());
  ReportLatencyAndRate(slim, "BatchGetAudits 64 keys, 8 clients, training view", fig);
  std::printf("  CPU per call  %8.3f ms (server + client, this process)\n", slim.CpuMsPerCall());
  fig->Add("BatchGetAudits, training view: CPU per call (server + client)", slim.CpuMsPerCall(),
           "ms", 0.5, "<=");

  if (floors) {
    // What the same 8 clients get from cheaper calls on the same cores: the least any call to
    // this server costs (an empty health check), and BatchGetAudits of one key. A p99 target
    // below these is below what gRPC does here, whatever BatchGetAudits does with its 64 keys.
    const double floor_seconds = std::max(1.5, seconds / 2);
    Loop health = ClosedLoop(server, floor_seconds, [](client::AuditClient& c, std::mt19937&) {
      StatusOr<std::string> h = c.HealthCheck();
      return h.ok() ? StatusOr<int64_t>(0) : StatusOr<int64_t>(h.status());
    });
    if (!health.ok("Health/Check")) return 1;
    Loop one = ClosedLoop(server, floor_seconds, batch_get(1, v1::AUDIT_VIEW_FULL));
    if (!one.ok("BatchGetAudits of 1 key")) return 1;
    std::printf(
        "floors: the same %d clients, cheaper calls (p99 target of the 64-key call: 2 ms)\n",
        kClients);
    for (const auto& [what, name, loop] :
         {std::tuple<const char*, const char*, const Loop*>{"Health/Check (empty answer)",
                                                            "Health/Check", &health},
          {"BatchGetAudits, 1 key", "BatchGetAudits 1 key", &one}}) {
      const double f50 = loop->Percentile(0.50), f99 = loop->Percentile(0.99);
      std::printf("  %-28s p50 %6.3f ms  p99 %6.3f ms  CPU per call %6.3f ms\n", what, f50, f99,
                  loop->CpuMsPerCall());
      fig->Add(std::string("floor, 8 clients: ") + name + " p50 latency", f50, "ms");
      fig->Add(std::string("floor, 8 clients: ") + name + " p99 latency", f99, "ms", 2.0, "<=");
      fig->Add(std::string("floor, 8 clients: ") + name + " CPU per call", loop->CpuMsPerCall(),
               "ms");
    }
    std::printf(
        "  a 64-key call costs %.3f ms of CPU more than the empty call, whose p99 is %.3f ms\n"
        "  already (8 clients on 2 cores: a call waits on about 4 calls' CPU)\n",
        cpu_ms_per_call - health.CpuMsPerCall(), health.Percentile(0.99));
  }
  (*srv)->Shutdown(std::chrono::milliseconds(100));
  return 0;
}

int BenchGeneration(const std::string& dir, int n_crops, const std::string& sim_bin,
                    bench::Figures* fig) {
  testing::SimProcess sim = testing::SimProcess::Start(sim_bin, {"--threads", "64"}, 3);
  if (!sim.ok()) return std::fprintf(stderr, "simulator: %s\n", sim.error().c_str()), 1;
  storage::BankOptions bo;
  bo.create_shards = 4;
  auto bank = storage::Bank::Open(dir + "/bank-gen", bo);
  if (!bank.ok()) return std::fprintf(stderr, "%s\n", bank.status().ToString().c_str()), 1;
  std::vector<CropRecord> crops = bench::BenchCrops(n_crops, 2);
  std::vector<storage::CropToEnqueue> q;
  for (int i = 0; i < n_crops; ++i) {
    visa::sim::CropSpec spec;
    spec.cls = *crops[i].annotation_class;
    spec.width = spec.height = 64;
    spec.seed = static_cast<uint64_t>(i + 1);
    q.push_back({crops[i], visa::sim::PaintCropJpeg(spec)});
  }
  auto enq = (*bank)->Enqueue(q, false);
  if (!enq.ok()) return std::fprintf(stderr, "%s\n", enq.status().ToString().c_str()), 1;

  vlm::VlmClientOptions vo;
  vo.endpoints = {{sim.base_url(), 48}};
  auto client = vlm::VlmClient::Create(vo);
  if (!client.ok()) return std::fprintf(stderr, "%s\n", client.status().ToString().c_str()), 1;
  audit::WorkerOptions wo;
  wo.prompt = AuditPrompt::Get().text;
  wo.prompt_version = AuditPrompt::Get().version;
  audit::AuditWorker worker(bank->get(), client->get(), wo);
  auto t0 = Clock::now();
  worker.Start();
  int64_t done = 0;
  while (Clock::now() - t0 < std::chrono::seconds(120)) {
    auto c = (*bank)->CountsByState();
    if (c.ok()) done = c->done + c->failed;
    if (done >= n_crops) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  double elapsed = std::chrono::duration<double>(Clock::now() - t0).count();
  worker.Drain(std::chrono::seconds(1));
  double rate = static_cast<double>(done) / elapsed;
  std::printf("end-to-end generation vs the simulator (no latency), %d crops, 48 in flight:\n",
              n_crops);
  std::printf("  %8.0f crops/s including the bank commit   target >= 1,000/s   %s\n", rate,
              rate >= 1000 && done >= n_crops ? "MET" : "MISSED");
  fig->Add("end-to-end generation (no latency): crops/s", done >= n_crops ? rate : 0, "crops/s",
           1000, ">=");
  return done >= n_crops ? 0 : 1;
}

}  // namespace

int main(int argc, char** argv) {
  cli::FlagSet flags("service_bench", "Benchmarks of the audit service.",
                     "build/bench/service_bench --seconds 5");
  int64_t audits = 50000, crops = 4000;
  double seconds = 5;
  std::string sim =
      (std::filesystem::path(argv[0]).parent_path().parent_path() / "bin" / "visa_vlm_sim")
          .string();
  flags.Int("audits", &audits, "audits in the bank for the BatchGetAudits run");
  flags.Double("seconds", &seconds, "duration of the BatchGetAudits run");
  flags.Int("crops", &crops, "crops of the generation run");
  flags.String("sim", &sim, "the VLM simulator binary");
  bool floors = true;
  flags.Bool("floors", &floors, "also time cheaper calls from the same clients (the floors)");
  std::string json_path;
  flags.String("json", &json_path, "also write the figures to this file as JSON");
  if (int rc = flags.ParseOrExit(std::vector<std::string>(argv + 1, argv + argc)); rc >= 0) {
    return rc;
  }
  audit::SetLogLevel(audit::LogLevel::kWarn);
  std::string dir = testing::MakeTempDir("service_bench");
  double load[1] = {0};
  getloadavg(load, 1);
  std::printf("load average %.1f on %ld cores\n", load[0], sysconf(_SC_NPROCESSORS_ONLN));
  bench::Figures fig("service_bench");
  fig.Param("audits", audits);
  fig.Param("seconds", seconds);
  fig.Param("crops", crops);
  fig.Param("load_average", load[0]);
  int rc = BenchBatchGet(dir, static_cast<int>(audits), seconds, floors, &fig);
  rc |= BenchGeneration(dir, static_cast<int>(crops), sim, &fig);
  std::filesystem::remove_all(dir);
  if (!json_path.empty() && !fig.Write(json_path)) return 1;
  return rc;
}

// Benchmarks of the audit service (issue 7), each figure printed beside its target:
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
#include <random>
#include <thread>
#include <vector>

#include "bench/cpu_time.h"
#include "bench/figures_json.h"
#include "client/audit_client.h"
#include "client/flags.h"
#include "core/prompt.h"
#include "server/audit_server.h"
#include "server/audit_worker.h"
#include "server/log.h"
#include "server/vlm/vlm_client.h"
#include "storage/bank.h"
#include "tests/service_harness.h"
#include "tests/tooling/painted_crop.h"
#include "tests/tooling/sim_process.h"

namespace {

using namespace visa;
using Clock = std::chrono::steady_clock;

std::vector<CropRecord> Crops(int n, int seed) {
  std::vector<CropRecord> out;
  for (int i = 0; i < n; ++i) {
    CropRecord c;
    char key[40];
    std::snprintf(key, sizeof key, "%08x%024x", seed, i);
    c.audit_key = key;
    c.instance_token = key;
    c.scene_token = "scene" + std::to_string(i % 50);
    c.sample_token = "sample" + std::to_string(i % 900);
    c.annotation_class = ObjectClassAt(i % kNumObjectClasses);
    c.camera = "CAM_FRONT";
    out.push_back(std::move(c));
  }
  return out;
}

int BenchBatchGet(const std::string& dir, int n_audits, double seconds, bench::Figures* fig) {
  storage::BankOptions bo;
  bo.create_shards = 4;
  auto bank = storage::Bank::Open(dir + "/bank-query", bo);
  if (!bank.ok()) return std::fprintf(stderr, "%s\n", bank.status().ToString().c_str()), 1;
  std::vector<CropRecord> crops = Crops(n_audits, 1);
  for (int i = 0; i < n_audits; i += 5000) {
    std::vector<AuditRecord> batch;
    for (int j = i; j < std::min(n_audits, i + 5000); ++j) {
      batch.push_back(testing::SampleAudit(crops[j], j));
    }
    if (Status s = (*bank)->CommitAudits(batch); !s.ok()) {
      return std::fprintf(stderr, "%s\n", s.ToString().c_str()), 1;
    }
  }
  server::TokenTable tokens;
  (void)tokens.Add(testing::TokenOf(testing::TestRole::kReader), server::Role::kReader);
  server::ServeConfig cfg;
  cfg.listen = "127.0.0.1:0";
  auto srv = server::AuditServer::Start(cfg, bank->get(), &tokens, nullptr);
  if (!srv.ok()) return std::fprintf(stderr, "%s\n", srv.status().ToString().c_str()), 1;

  constexpr int kClients = 8, kKeys = 64;
  std::vector<std::vector<double>> lat(kClients);
  std::atomic<int64_t> audits{0}, calls{0};
  bench::CpuClock cpu;
  std::atomic<bool> failed{false};
  auto until = Clock::now() + std::chrono::duration<double>(seconds);
  std::vector<std::thread> threads;
  for (int t = 0; t < kClients; ++t) {
    threads.emplace_back([&, t] {
      client::ClientOptions o;
      o.server = "127.0.0.1:" + std::to_string((*srv)->port());
      o.token = testing::TokenOf(testing::TestRole::kReader);
      auto c = client::AuditClient::Connect(o);
      std::mt19937 rng(t + 1);
      std::vector<std::string> keys(kKeys);
      v1::BatchGetAuditsResponse resp;
      int warmup = 50;
      while (Clock::now() < until) {
        for (auto& k : keys) k = crops[rng() % crops.size()].audit_key;
        resp.Clear();
        auto t0 = Clock::now();
        Status s = (*c)->BatchGetRaw(keys, &resp);
        double ms = std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
        if (!s.ok() || resp.records_size() != kKeys) {
          failed = true;
          return;
        }
        ++calls;
        if (warmup > 0) {
          --warmup;
          continue;
        }
        lat[t].push_back(ms);
        audits += resp.records_size();
      }
    });
  }
  auto t0 = Clock::now();
  for (auto& th : threads) th.join();
  double elapsed = std::chrono::duration<double>(Clock::now() - t0).count();
  const double cpu_s = cpu.SelfSeconds();
  if (failed) return std::fprintf(stderr, "BatchGetAudits failed\n"), 1;
  std::vector<double> all;
  for (auto& v : lat) all.insert(all.end(), v.begin(), v.end());
  // A window the warm-up calls used up measures nothing: say so rather than report an empty
  // percentile as a met target.
  if (all.size() < 100) {
    return std::fprintf(stderr,
                        "BatchGetAudits: only %zu calls measured after warm-up in %.1f s; run "
                        "longer (--seconds)\n",
                        all.size(), elapsed),
           1;
  }
  double p50 = testing::Percentile(all, 0.50), p99 = testing::Percentile(all, 0.99);
  double rate = static_cast<double>(audits.load()) / elapsed;
  std::printf("BatchGetAudits, 64 keys, 8 clients, %d audits in the bank, %zu calls:\n", n_audits,
              all.size());
  std::printf("  p50 latency   %8.3f ms\n", p50);
  std::printf("  p99 latency   %8.3f ms   target <= 2 ms        %s\n", p99,
              p99 <= 2.0 ? "MET" : "MISSED");
  std::printf("  throughput    %8.0f audits/s   target >= 100,000/s   %s\n", rate,
              rate >= 100000 ? "MET" : "MISSED");
  const double cpu_ms_per_call = 1000.0 * cpu_s / static_cast<double>(std::max<int64_t>(1, calls));
  const double per_cpu = 64.0 * static_cast<double>(calls.load()) / cpu_s;
  std::printf(
      "  CPU per call  %8.3f ms (server + client, this process) = %.0f audits per CPU-second\n"
      "                on 2 idle cores: at most %.0f audits/s, p99 <= 2 ms needs <= 0.5 ms  %s\n",
      cpu_ms_per_call, per_cpu, 2 * per_cpu, cpu_ms_per_call <= 0.5 ? "MET" : "MISSED");
  fig->Add("BatchGetAudits 64 keys, 8 clients: p50 latency", p50, "ms");
  fig->Add("BatchGetAudits 64 keys, 8 clients: p99 latency", p99, "ms", 2.0, "<=");
  fig->Add("BatchGetAudits 64 keys, 8 clients: audits/s", rate, "audits/s", 100000, ">=");
  fig->Add("BatchGetAudits: CPU per call (server + client)", cpu_ms_per_call, "ms", 0.5, "<=");
  fig->Add("BatchGetAudits: audits per CPU-second", per_cpu, "audits/s", 50000, ">=");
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
  std::vector<CropRecord> crops = Crops(n_crops, 2);
  std::vector<storage::CropToEnqueue> q;
  for (int i = 0; i < n_crops; ++i) {
    testing::CropSpec spec;
    spec.cls = *crops[i].annotation_class;
    spec.width = spec.height = 64;
    spec.seed = static_cast<uint64_t>(i + 1);
    q.push_back({crops[i], testing::PaintCropJpeg(spec)});
  }
  auto enq = (*bank)->Enqueue(q, false);
  if (!enq.ok()) return std::fprintf(stderr, "%s\n", enq.status().ToString().c_str()), 1;

  vlm::VlmClientOptions vo;
  vo.endpoints = {{sim.base_url(), 48}};
  auto client = vlm::VlmClient::Create(vo);
  if (!client.ok()) return std::fprintf(stderr, "%s\n", client.status().ToString().c_str()), 1;
  server::WorkerOptions wo;
  wo.prompt = AuditPrompt::Get().text;
  wo.prompt_version = AuditPrompt::Get().version;
  server::AuditWorker worker(bank->get(), client->get(), wo);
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
  std::string sim = (std::filesystem::path(argv[0]).parent_path().parent_path() / "tests" /
                     "tooling" / "visa_vlm_sim")
                        .string();
  flags.Int("audits", &audits, "audits in the bank for the BatchGetAudits run");
  flags.Double("seconds", &seconds, "duration of the BatchGetAudits run");
  flags.Int("crops", &crops, "crops of the generation run");
  flags.String("sim", &sim, "the VLM simulator binary");
  std::string json_path;
  flags.String("json", &json_path, "also write the figures to this file as JSON");
  if (int rc = flags.ParseOrExit(std::vector<std::string>(argv + 1, argv + argc)); rc >= 0) {
    return rc;
  }
  server::SetLogLevel(server::LogLevel::kWarn);
  std::string dir = testing::MakeTempDir("service_bench");
  double load[1] = {0};
  getloadavg(load, 1);
  std::printf("load average %.1f on %ld cores\n", load[0], sysconf(_SC_NPROCESSORS_ONLN));
  bench::Figures fig("service_bench");
  fig.Param("audits", audits);
  fig.Param("seconds", seconds);
  fig.Param("crops", crops);
  fig.Param("load_average", load[0]);
  int rc = BenchBatchGet(dir, static_cast<int>(audits), seconds, &fig);
  rc |= BenchGeneration(dir, static_cast<int>(crops), sim, &fig);
  std::filesystem::remove_all(dir);
  if (!json_path.empty() && !fig.Write(json_path)) return 1;
  return rc;
}

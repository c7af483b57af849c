// visa_service_load: trainer clients calling BatchGetAudits on a real `visa serve`
// while it generates audits against the VLM simulator. Reports errors, latency (p50, p99,
// max), calls/s and the server's peak resident memory; exits 1 on any error, or when the
// generation did not run during the window. ctest runs it for 5 s (service_load_e2e_test); run
// it on demand for the load figure of docs/reliability.md (section 8):
//
//   build/tests/visa_service_load [--duration-s 60] [--clients 16] [--keys 64]
//
// Each client has its own channel and token, asks for random keys of the submitted dataset
// (some audited already, some not yet: both are normal answers) and checks every answer: one
// entry per key, found records for requested keys only. The dataset is sized so that the
// generation lasts about the whole window.
#include <signal.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <functional>
#include <random>
#include <set>
#include <thread>
#include <vector>

#include "cli/flags.h"
#include "client/audit_client.h"
#include "tests/service_harness.h"
#include "tests/tooling/sim_process.h"

namespace {

using namespace visa;
using Clock = std::chrono::steady_clock;

struct ClientFigures {
  std::vector<double> latency_ms;
  int64_t found = 0, missing = 0, errors = 0;
  std::string first_error;
};

void RunClient(const std::string& address, const std::vector<std::string>& keys, int n_keys,
               int seed, Clock::time_point until, ClientFigures* out) {
  client::ClientOptions o;
  o.server = address;
  o.token = testing::TokenOf(testing::TestRole::kReader);
  o.timeout = std::chrono::seconds(10);
  StatusOr<std::unique_ptr<client::AuditClient>> c = client::AuditClient::Connect(o);
  if (!c.ok()) {
    ++out->errors;
    out->first_error = c.status().ToString();
    return;
  }
  std::mt19937 rng(static_cast<unsigned>(seed));
  std::vector<std::string> ask(static_cast<size_t>(n_keys));
  while (Clock::now() < until) {
    for (std::string& k : ask) k = keys[rng() % keys.size()];
    auto t0 = Clock::now();
    StatusOr<client::AuditBatch> b = (*c)->BatchGetAudits(ask);
    out->latency_ms.push_back(std::chrono::duration<double, std::milli>(Clock::now() - t0).count());
    std::string wrong;
    if (!b.ok()) {
      wrong = b.status().ToString();
    } else if (b->found.size() + b->missing.size() != ask.size()) {
      wrong = "answer has " + std::to_string(b->found.size() + b->missing.size()) +
              " entries for " + std::to_string(ask.size()) + " keys";
    } else {
      std::set<std::string> asked(ask.begin(), ask.end());
      for (const AuditRecord& r : b->found) {
        if (asked.count(r.key()) == 0) wrong = "a record for a key not asked: " + r.key();
      }
      out->found += static_cast<int64_t>(b->found.size());
      out->missing += static_cast<int64_t>(b->missing.size());
    }
    if (!wrong.empty()) {
      if (out->errors++ == 0) out->first_error = wrong;
    }
  }
}

int64_t Finished(client::AuditClient* c) {
  StatusOr<v1::Progress> p = c->GetProgress();
  return p.ok() ? p->done() + p->failed() : -1;
}

}  // namespace

int main(int argc, char** argv) {
  cli::FlagSet flags("visa_service_load",
                     "Trainer clients calling BatchGetAudits on a real `visa serve` while it "
                     "generates audits against the VLM simulator; prints errors, p50/p99 "
                     "latency and the server's peak memory. Exit 1 on any error.",
                     "visa_service_load --duration-s 60 --clients 16");
  double duration_s = 60;
  int64_t clients = 16, keys_per_call = 64;
  flags.Double("duration-s", &duration_s, "how long the clients call, seconds");
  flags.Int("clients", &clients, "concurrent trainer clients (one channel each)");
  flags.Int("keys", &keys_per_call, "keys per BatchGetAudits call");
  if (int rc = flags.ParseOrExit(std::vector<std::string>(argv + 1, argv + argc)); rc >= 0) {
    return rc;
  }
  if (duration_s <= 0 || clients < 1 || keys_per_call < 1 || keys_per_call > 1024) {
    std::fprintf(stderr,
                 "visa_service_load: --duration-s > 0, --clients >= 1, --keys in "
                 "[1, 1024]\n");
    return 2;
  }

  const std::string dir = testing::MakeTempDir("service_load");
  // About 40 crops/s with 8 in flight and 200 ms per answer: enough for the whole window.
  const int n_crops = std::max(200, static_cast<int>(duration_s * 45));
  std::vector<CropRecord> crops = testing::WriteCropDataset(dir, n_crops, 3);
  std::vector<std::string> keys;
  for (const CropRecord& c : crops) keys.push_back(c.audit_key);

  testing::SimProcess sim = testing::SimProcess::Start(
      VISA_SIM_BIN, {"--latency-ms", "200", "--latency-dist", "exponential"}, 17);
  if (!sim.ok()) return std::fprintf(stderr, "simulator: %s\n", sim.error().c_str()), 1;
  testing::ServerProcess server =
      testing::ServerProcess::Start(dir, {"--vlm-endpoints", sim.base_url(), "--vlm-max-in-flight",
                                          "8", "--bank-shards", "4", "--server-log-level", "warn"});
  if (server.port() <= 0) return std::fprintf(stderr, "visa serve did not start\n"), 1;
  testing::RunResult sub =
      testing::RunProcess({VISA_BIN, "submit", "--server", server.address(), "--token-file",
                           dir + "/writer.tokens", "--manifest", dir + "/manifest.jsonl"});
  if (sub.exit_code != 0) return std::fprintf(stderr, "visa submit: %s\n", sub.err.c_str()), 1;
  std::unique_ptr<client::AuditClient> progress = server.Client(testing::TestRole::kReader);
  if (progress == nullptr) return 1;

  const int64_t finished_before = Finished(progress.get());
  const auto t0 = Clock::now();
  const auto until =
      t0 + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(duration_s));
  std::vector<ClientFigures> figures(static_cast<size_t>(clients));
  std::vector<std::thread> threads;
  for (int i = 0; i < clients; ++i) {
    threads.emplace_back(RunClient, server.address(), std::cref(keys),
                         static_cast<int>(keys_per_call), i + 1, until, &figures[i]);
  }
  for (std::thread& t : threads) t.join();
  const double elapsed = std::chrono::duration<double>(Clock::now() - t0).count();
  const int64_t finished_after = Finished(progress.get());
  const double peak_rss = visa::testing::ProcessMemoryMib(server.child().pid());

  std::vector<double> all;
  int64_t errors = 0, found = 0, missing = 0;
  std::string first_error;
  for (const ClientFigures& f : figures) {
    all.insert(all.end(), f.latency_ms.begin(), f.latency_ms.end());
    errors += f.errors;
    found += f.found;
    missing += f.missing;
    if (first_error.empty()) first_error = f.first_error;
  }
  const bool generating = finished_after > finished_before && finished_before >= 0;
  std::printf("BatchGetAudits load beside generation: %lld clients x %lld keys for %.1f s\n",
              static_cast<long long>(clients), static_cast<long long>(keys_per_call), elapsed);
  std::printf("  calls          %10zu   (%.0f/s; %lld records found, %lld keys not audited yet)\n",
              all.size(), static_cast<double>(all.size()) / elapsed, static_cast<long long>(found),
              static_cast<long long>(missing));
  std::printf("  errors         %10lld   target 0   %s%s%s\n", static_cast<long long>(errors),
              errors == 0 ? "MET" : "MISSED", errors ? ": " : "", first_error.c_str());
  std::printf("  latency p50    %10.2f ms\n", testing::Percentile(all, 0.50));
  std::printf("  latency p99    %10.2f ms\n", testing::Percentile(all, 0.99));
  std::printf("  latency max    %10.2f ms\n", testing::Percentile(all, 1.0));
  std::printf("  server peak RSS %9.1f MiB (VmHWM of visa serve)\n", peak_rss);
  std::printf("  generation     %10lld audits committed during the window (%lld of %d in all)\n",
              static_cast<long long>(finished_after - finished_before),
              static_cast<long long>(finished_after), n_crops);

  server.child().Kill(SIGTERM);
  const int rc = server.child().Wait();
  if (rc != 0) std::fprintf(stderr, "visa serve exited %d:\n%s\n", rc, server.log().c_str());
  const bool ok = errors == 0 && !all.empty() && generating && rc == 0;
  if (!generating) std::fprintf(stderr, "the generation did not run during the window\n");
  if (ok) std::filesystem::remove_all(dir);
  return ok ? 0 : 1;
}

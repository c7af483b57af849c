// BatchGetAudits as a trainer uses it: N concurrent clients, each with its own
// channel, ask a running `visa serve` for batches of random keys from a key file and decode the
// answers into AuditRecords (client/audit_client.h), for a fixed time. Prints the call latency
// (p50, p99) and the audits/s of all clients together.
//
//   build/bench/query_bench --server 127.0.0.1:50051 --token-file reader.tokens
//       --keys keys.txt [--clients 8] [--batch 64] [--seconds 3] [--json FILE]
//
// The keys file has one audit key per line (bench/run writes it from the export that the
// Python baselines read, so both sides ask for the same keys).
#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <fstream>
#include <random>
#include <thread>
#include <vector>

#include "bench/figures_json.h"
#include "cli/flags.h"
#include "client/audit_client.h"

namespace {

using Clock = std::chrono::steady_clock;

double Percentile(std::vector<double> v, double q) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  return v[static_cast<size_t>(q * static_cast<double>(v.size() - 1))];
}

}  // namespace

int main(int argc, char** argv) {
  std::string server, token_file, keys_path, json_path;
  int64_t clients = 8, batch = 64, warmup = 20;
  double seconds = 3;
  visa::cli::FlagSet flags("query_bench",
                           "BatchGetAudits latency and throughput under concurrent clients.",
                           "build/bench/query_bench --server 127.0.0.1:50051 --token-file "
                           "reader.tokens --keys keys.txt --clients 8");
  flags.String("server", &server, "host:port of visa serve", true);
  flags.String("token-file", &token_file, "reader token file", true);
  flags.String("keys", &keys_path, "audit keys to ask for, one per line", true);
  flags.Int("clients", &clients, "concurrent clients (one thread and channel each)");
  flags.Int("batch", &batch, "keys per BatchGetAudits call");
  flags.Int("warmup", &warmup, "untimed calls per client first");
  flags.Double("seconds", &seconds, "timed duration");
  flags.String("json", &json_path, "also write the figures here as JSON (bench/run's schema)");
  if (int rc = flags.ParseOrExit(std::vector<std::string>(argv + 1, argv + argc)); rc >= 0) {
    return rc;
  }
  if (clients < 1 || batch < 1 || !(seconds > 0)) {
    std::fprintf(stderr, "query_bench: --clients and --batch >= 1, --seconds > 0\n");
    return 2;
  }
  std::vector<std::string> keys;
  {
    std::ifstream in(keys_path);
    for (std::string line; std::getline(in, line);) {
      if (!line.empty()) keys.push_back(line);
    }
  }
  if (keys.empty())
    return std::fprintf(stderr, "query_bench: no keys in %s\n", keys_path.c_str()), 2;
  auto token = visa::client::ReadToken(token_file, "--token-file");
  if (!token.ok()) return std::fprintf(stderr, "%s\n", token.status().ToString().c_str()), 2;

  std::vector<std::vector<double>> lat(clients);
  std::atomic<int64_t> audits{0};
  std::atomic<int> ready{0};
  std::atomic<bool> failed{false}, go{false};
  Clock::time_point until;
  std::vector<std::thread> threads;
  for (int t = 0; t < clients; ++t) {
    threads.emplace_back([&, t] {
      visa::client::ClientOptions o;
      o.server = server;
      o.token = *token;
      auto c = visa::client::AuditClient::Connect(o);
      if (!c.ok()) {
        std::fprintf(stderr, "query_bench: %s\n", c.status().ToString().c_str());
        failed = true;
        ++ready;
        return;
      }
      std::mt19937_64 rng(static_cast<uint64_t>(t) + 1);
      std::vector<std::string> ask(batch);
      auto call = [&]() -> bool {
        for (auto& k : ask) k = keys[rng() % keys.size()];
        auto r = (*c)->BatchGetAudits(ask);
        if (!r.ok() || static_cast<int64_t>(r->found.size()) != batch) {
          std::fprintf(stderr, "query_bench: %s\n",
                       r.ok() ? "keys missing from the bank" : r.status().ToString().c_str());
          failed = true;
          return false;
        }
        return true;
      };
      for (int64_t w = 0; w < warmup; ++w) {
        if (!call()) break;
      }
      ++ready;
      while (!go) std::this_thread::yield();
      while (!failed && Clock::now() < until) {
        auto t0 = Clock::now();
        if (!call()) return;
        lat[t].push_back(std::chrono::duration<double, std::milli>(Clock::now() - t0).count());
        audits += batch;
      }
    });
  }
  while (ready < clients) std::this_thread::sleep_for(std::chrono::milliseconds(1));
  const auto t0 = Clock::now();
  until = t0 + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(seconds));
  go = true;
  for (auto& th : threads) th.join();
  const double elapsed = std::chrono::duration<double>(Clock::now() - t0).count();
  if (failed) return 1;
  std::vector<double> all;
  for (auto& v : lat) all.insert(all.end(), v.begin(), v.end());
  const double p50 = Percentile(all, 0.50), p99 = Percentile(all, 0.99);
  const double rate = static_cast<double>(audits.load()) / elapsed;
  std::printf(
      "BatchGetAudits, %lld keys, %lld clients, %zu calls: p50 %.3f ms  p99 %.3f ms  "
      "%.0f audits/s\n",
      static_cast<long long>(batch), static_cast<long long>(clients), all.size(), p50, p99, rate);
  if (!json_path.empty()) {
    visa::bench::Figures f("query_bench");
    f.Add("BatchGetAudits p50 latency", p50, "ms");
    f.Add("BatchGetAudits p99 latency", p99, "ms");
    f.Add("BatchGetAudits throughput", rate, "audits/s");
    f.Param("clients", clients);
    f.Param("batch", batch);
    f.Param("calls", all.size());
    if (!f.Write(json_path)) return 1;
  }
  return 0;
}

// What WatchProgress watchers cost the queries: BatchGetAudits p99 latency
// against a real server over loopback, on a bank of a few hundred thousand rows
// (each progress figure is a count over every row), with no watcher and then
// with many (600 by default) watching at once. Target: with the watchers, p99
// within 2x of its value without them. Also printed: a new watcher's first
// message with the watchers open, and how many progress queries the server ran
// per second (one per tick for all watchers, whatever their number).
//
//   build/bench/watch_bench [--rows 300000] [--watchers 600] [--interval-ms
//   1000]
//                           [--seconds 5] [--json FILE]
//
// The watchers are callback streams on 8 channels (no thread each); the queries
// come from 4 clients in a closed loop, 64 random keys a call, read from the
// bank (--cache-mb 0, the default: as in a first epoch, where the count queries
// compete with the reads), so what moves p99 is what the watchers cost the
// server. Uses a temporary directory.
#include <grpcpp/grpcpp.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <mutex>
#include <random>
#include <thread>
#include <vector>

#include "audit/log.h"
#include "bench/bench_crops.h"
#include "bench/figures_json.h"
#include "cli/flags.h"
#include "client/audit_client.h"
#include "server/audit_server.h"
#include "storage/bank.h"
#include "storage/sample_records.h"
#include "tests/service_harness.h"
#include "visa/v1/audit_service.grpc.pb.h"

namespace {

using namespace visa;
using Clock = std::chrono::steady_clock;

constexpr int kQueryClients = 4, kKeys = 64, kWatchChannels = 8;

// One watcher: reads WatchProgress messages until cancelled.
class Watcher final : public grpc::ClientReadReactor<v1::WatchProgressResponse> {
 public:
  Watcher(v1::AuditService::Stub* stub, const std::string& token, int interval_ms) {
    ctx_.AddMetadata("authorization", "Bearer " + token);
    v1::WatchProgressRequest req;
    req.set_interval_ms(interval_ms);
    opened_ = Clock::now();
    stub->async()->WatchProgress(&ctx_, &req, this);
    StartRead(&msg_);
    StartCall();
  }
  void OnReadDone(bool ok) override {
    if (!ok) return;
    if (messages_.fetch_add(1) == 0) {
      first_ms_ = std::chrono::duration<double, std::milli>(Clock::now() - opened_).count();
    }
    StartRead(&msg_);
  }
  void OnDone(const grpc::Status& s) override {
    std::lock_guard lock(mu_);
    status_ = s;
    done_ = true;
    cv_.notify_all();
  }
  void Cancel() { ctx_.TryCancel(); }
  void WaitDone() {
    std::unique_lock lock(mu_);
    cv_.wait(lock, [&] { return done_; });
  }
  int64_t messages() const { return messages_.load(); }
  double first_ms() const { return first_ms_; }  // valid once messages() > 0
  grpc::Status status() {
    std::lock_guard lock(mu_);
    return status_;
  }

 private:
  grpc::ClientContext ctx_;
  v1::WatchProgressResponse msg_;
  Clock::time_point opened_;
  std::atomic<int64_t> messages_{0};
  double first_ms_ = 0;
  std::mutex mu_;
  std::condition_variable cv_;
  bool done_ = false;
  grpc::Status status_;
};

// BatchGetAudits latencies (ms) of kQueryClients clients in a closed loop for
// `seconds` (the first 20 calls of each are warm-up); empty on error (printed).
std::vector<double> QueryLoop(const std::string& server, const std::vector<CropRecord>& crops,
                              double seconds) {
  std::vector<std::vector<double>> lat(kQueryClients);
  std::atomic<bool> failed{false};
  const auto until = Clock::now() + std::chrono::duration<double>(seconds);
  std::vector<std::thread> threads;
  for (int t = 0; t < kQueryClients; ++t) {
    threads.emplace_back([&, t] {
      client::ClientOptions o;
      o.server = server;
      o.token = testing::TokenOf(testing::TestRole::kReader);
      auto c = client::AuditClient::Connect(o);
      if (!c.ok()) {
        std::fprintf(stderr, "connect: %s\n", c.status().ToString().c_str());
        failed = true;
        return;
      }
      std::mt19937 rng(static_cast<unsigned>(t + 1));
      v1::BatchGetAuditsResponse resp;
      std::vector<std::string> keys(kKeys);
      for (int warmup = 20; Clock::now() < until; --warmup) {
        for (auto& k : keys) k = crops[rng() % crops.size()].audit_key;
        const auto t0 = Clock::now();
        Status s = (*c)->BatchGetRaw(keys, &resp);
        const double ms = std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
        if (!s.ok() || resp.records_size() != kKeys) {
          std::fprintf(stderr, "BatchGetAudits: %s\n", s.ToString().c_str());
          failed = true;
          return;
        }
        if (warmup <= 0) lat[t].push_back(ms);
      }
    });
  }
  for (auto& th : threads) th.join();
  std::vector<double> all;
  if (failed) return all;
  for (auto& v : lat) all.insert(all.end(), v.begin(), v.end());
  return all;
}

}  // namespace

int main(int argc, char** argv) {
  cli::FlagSet flags("watch_bench",
                     "BatchGetAudits p99 latency with and without many "
                     "WatchProgress watchers.",
                     "build/bench/watch_bench --rows 300000 --watchers 600");
  int64_t rows = 300000, watchers = 600, interval_ms = 1000, cache_mb = 0;
  double seconds = 5;
  std::string json_path;
  flags.Int("rows", &rows, "audits in the bank (each progress figure counts them all)");
  flags.Int("watchers", &watchers, "WatchProgress streams open during the second run");
  flags.Int("interval-ms", &interval_ms, "the watchers' interval_ms (at least 100)");
  flags.Double("seconds", &seconds, "duration of each BatchGetAudits run");
  flags.Int("cache-mb", &cache_mb,
            "the server's BatchGetAudits cache (server.cache_mb; 0 = every "
            "call reads the bank, "
            "as a first epoch does, beside the count queries)");
  flags.String("json", &json_path, "also write the figures to this file as JSON");
  if (int rc = flags.ParseOrExit(std::vector<std::string>(argv + 1, argv + argc)); rc >= 0) {
    return rc;
  }
  if (rows < kKeys || watchers < 1 || interval_ms < 100 || seconds <= 0) {
    std::fprintf(stderr, "watch_bench: --rows >= 64, --watchers >= 1, --interval-ms >= 100\n");
    return 2;
  }
  audit::SetLogLevel(audit::LogLevel::kWarn);
  const std::string dir = testing::MakeTempDir("watch_bench");
  double load[1] = {0};
  getloadavg(load, 1);
  std::printf("load average %.1f on %ld cores\n", load[0], sysconf(_SC_NPROCESSORS_ONLN));
  bench::Figures fig("watch_bench");
  fig.Param("rows", rows);
  fig.Param("watchers", watchers);
  fig.Param("interval_ms", interval_ms);
  fig.Param("seconds", seconds);
  fig.Param("cache_mb", cache_mb);
  fig.Param("load_average", load[0]);

  storage::BankOptions bo;
  bo.create_shards = 4;
  auto bank = storage::Bank::Open(dir + "/bank", bo);
  if (!bank.ok()) return std::fprintf(stderr, "%s\n", bank.status().ToString().c_str()), 1;
  const std::vector<CropRecord> crops = bench::BenchCrops(static_cast<int>(rows), 3);
  const auto fill0 = Clock::now();
  for (size_t i = 0; i < crops.size(); i += 5000) {
    std::vector<AuditRecord> batch;
    for (size_t j = i; j < std::min(crops.size(), i + 5000); ++j) {
      batch.push_back(storage::SampleAudit(crops[j], static_cast<int>(j)));
    }
    if (Status s = (*bank)->CommitAudits(batch); !s.ok()) {
      return std::fprintf(stderr, "%s\n", s.ToString().c_str()), 1;
    }
  }
  auto counts = (*bank)->CountsByState();
  if (!counts.ok()) return std::fprintf(stderr, "%s\n", counts.status().ToString().c_str()), 1;
  const auto q0 = Clock::now();
  (void)(*bank)->CountsByState();
  const double count_ms = std::chrono::duration<double, std::milli>(Clock::now() - q0).count();
  std::printf(
      "bank: %lld rows in 4 shards (written in %.1f s); one progress "
      "count takes %.1f ms\n",
      static_cast<long long>(counts->total()),
      std::chrono::duration<double>(Clock::now() - fill0).count(), count_ms);
  fig.Add("bank rows", static_cast<double>(counts->total()), "rows");
  fig.Add("one progress count query", count_ms, "ms");

  server::TokenTable tokens;
  (void)tokens.Add(testing::TokenOf(testing::TestRole::kReader), server::Role::kReader);
  config::ServeConfig cfg;
  cfg.listen = "127.0.0.1:0";
  cfg.cache_mb = cache_mb;
  cfg.limits.max_watchers_per_token = watchers + 1;  // one token opens them all here
  auto srv = server::AuditServer::Start(cfg, bank->get(), &tokens, nullptr);
  if (!srv.ok()) return std::fprintf(stderr, "%s\n", srv.status().ToString().c_str()), 1;
  const std::string address = "127.0.0.1:" + std::to_string((*srv)->port());

  // A warm-up (with a cache: records into it, as a trainer's first epoch), then
  // the runs.
  if (QueryLoop(address, crops, 1.0).empty()) return 1;
  std::vector<double> quiet = QueryLoop(address, crops, seconds);
  if (quiet.size() < 100) return std::fprintf(stderr, "too few calls without watchers\n"), 1;

  std::vector<std::shared_ptr<grpc::Channel>> channels;
  std::vector<std::unique_ptr<v1::AuditService::Stub>> stubs;
  for (int i = 0; i < kWatchChannels; ++i) {
    grpc::ChannelArguments a;
    a.SetInt("visa.watch_bench.channel",
             i);  // distinct channels, not one shared subchannel
    channels.push_back(grpc::CreateCustomChannel(address, grpc::InsecureChannelCredentials(), a));
    stubs.push_back(v1::AuditService::NewStub(channels.back()));
  }
  const std::string token = testing::TokenOf(testing::TestRole::kReader);
  std::vector<std::unique_ptr<Watcher>> open;
  const auto opening = Clock::now();
  for (int64_t i = 0; i < watchers; ++i) {
    open.push_back(std::make_unique<Watcher>(stubs[static_cast<size_t>(i % kWatchChannels)].get(),
                                             token, static_cast<int>(interval_ms)));
  }
  for (auto until = Clock::now() + std::chrono::seconds(60); Clock::now() < until;) {
    bool all =
        std::all_of(open.begin(), open.end(), [](const auto& w) { return w->messages() > 0; });
    if (all) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  int64_t started = 0;
  for (const auto& w : open) started += w->messages() > 0 ? 1 : 0;
  std::printf(
      "%lld of %lld watchers had their first message %.2f s after the "
      "first opened\n",
      static_cast<long long>(started), static_cast<long long>(watchers),
      std::chrono::duration<double>(Clock::now() - opening).count());
  if (started < watchers) {
    for (const auto& w : open) {
      if (w->messages() == 0) {
        w->Cancel();
        w->WaitDone();
        std::fprintf(stderr, "a watcher had no message: %s\n", w->status().error_message().c_str());
        break;
      }
    }
    return 1;
  }
  int64_t messages0 = 0;
  for (const auto& w : open) messages0 += w->messages();
  const auto busy0 = Clock::now();
  const int64_t queries0 = (*srv)->progress_queries();
  std::vector<double> busy = QueryLoop(address, crops, seconds);
  const double busy_s = std::chrono::duration<double>(Clock::now() - busy0).count();
  const int64_t queries = (*srv)->progress_queries() - queries0;
  int64_t messages1 = 0;
  for (const auto& w : open) messages1 += w->messages();
  // One more watcher, with the others open: how long its first message takes.
  Watcher late(stubs[0].get(), token, static_cast<int>(interval_ms));
  for (auto until = Clock::now() + std::chrono::seconds(30);
       late.messages() == 0 && Clock::now() < until;) {
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  const double late_ms = late.messages() > 0 ? late.first_ms() : -1;
  late.Cancel();
  late.WaitDone();
  for (auto& w : open) w->Cancel();
  for (auto& w : open) w->WaitDone();
  if (busy.size() < 100) return std::fprintf(stderr, "too few calls with watchers\n"), 1;

  const double p50_0 = testing::Percentile(quiet, 0.5), p99_0 = testing::Percentile(quiet, 0.99);
  const double p50_w = testing::Percentile(busy, 0.5), p99_w = testing::Percentile(busy, 0.99);
  const double max_0 = *std::max_element(quiet.begin(), quiet.end());
  const double max_w = *std::max_element(busy.begin(), busy.end());
  const double ratio = p99_w / p99_0;
  std::printf(
      "BatchGetAudits, %d keys, %d clients, %lld rows, server.cache_mb "
      "= %lld:\n",
      kKeys, kQueryClients, static_cast<long long>(rows), static_cast<long long>(cache_mb));
  std::printf(
      "  no watchers     p50 %7.3f ms  p99 %7.3f ms  max %7.3f ms  "
      "(%zu calls)\n",
      p50_0, p99_0, max_0, quiet.size());
  std::printf(
      "  %lld watchers   p50 %7.3f ms  p99 %7.3f ms  max %7.3f ms  "
      "(%zu calls; %lld "
      "messages sent, %.0f/s)\n",
      static_cast<long long>(watchers), p50_w, p99_w, max_w, busy.size(),
      static_cast<long long>(messages1 - messages0),
      static_cast<double>(messages1 - messages0) / busy_s);
  std::printf(
      "  p99 with watchers / without: %.2f   target: p99 within 2x of "
      "the no-watcher "
      "value (ratio <= 2)   %s\n",
      ratio, ratio <= 2.0 ? "MET" : "MISSED");
  std::printf("  a new watcher's first message with %lld open: %.1f ms\n",
              static_cast<long long>(watchers), late_ms);
  std::printf(
      "  progress count queries during the run: %lld (%.1f/s) for %lld "
      "watchers at %lld "
      "ms\n",
      static_cast<long long>(queries), static_cast<double>(queries) / busy_s,
      static_cast<long long>(watchers), static_cast<long long>(interval_ms));
  fig.Add("BatchGetAudits p99, no watchers", p99_0, "ms");
  fig.Add("BatchGetAudits p99, with watchers", p99_w, "ms");
  fig.Add("BatchGetAudits p99 with watchers / without", ratio, "x", 2.0, "<=");
  fig.Add("BatchGetAudits max, no watchers", max_0, "ms");
  fig.Add("BatchGetAudits max, with watchers", max_w, "ms");
  fig.Add("first message of a new watcher, watchers open", late_ms, "ms");
  fig.Add("progress count queries per second, watchers open", static_cast<double>(queries) / busy_s,
          "queries/s");
  (*srv)->Shutdown(std::chrono::milliseconds(100));
  std::filesystem::remove_all(dir);
  if (!json_path.empty() && !fig.Write(json_path)) return 1;
  return 0;
}

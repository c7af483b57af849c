// VLM client throughput against the simulator process on loopback (client and simulator share
// this machine's cores), printing each figure beside its target:
//   1. requests/s with no added latency (target >= 2,000/s), and the CPU that costs: client
//      and simulator together, per request (2 cores at 2,000/s leave 1 ms of CPU per request);
//   2. with 100 ms latency and 64 requests in flight, the share of the ideal 640 requests/s
//      (target >= 97%), and the mean latency the client saw beyond the 100 ms added.
// The feeding loop is the audit server's: lease FreeCapacity() crops, submit, wait for a done.
//
//   ./build/bench/vlm_client_bench [--requests N] [--sim PATH] [--json FILE]
#include <unistd.h>

#include <chrono>
#include <condition_variable>
#include <cstdio>
#include <cstdlib>
#include <mutex>
#include <string>
#include <vector>

#include "bench/cpu_time.h"
#include "bench/figures_json.h"
#include "cli/flags.h"
#include "vlm/vlm_client.h"
#include "sim/painted_crop.h"
#include "tests/tooling/sim_process.h"

namespace {

using Clock = std::chrono::steady_clock;

struct RunFigures {
  double seconds = 0;
  double cpu_seconds = 0;  // this process and the simulator, over the whole run
  int ok = 0;
  int failed = 0;
  double latency_sum_ms = 0;  // of successful requests, as the client measured them
};

RunFigures Run(const std::string& sim_bin, const std::vector<std::string>& sim_args, int limit,
               int n, const std::vector<std::string>& crops) {
  RunFigures f;
  visa::bench::CpuClock cpu;
  {
    visa::testing::SimProcess sim = visa::testing::SimProcess::Start(sim_bin, sim_args, 1);
    if (!sim.ok()) {
      std::fprintf(stderr, "%s\n", sim.error().c_str());
      std::exit(1);
    }
    visa::vlm::VlmClientOptions o;
    o.endpoints = {{sim.base_url(), limit}};
    auto client = visa::vlm::VlmClient::Create(o);
    if (!client.ok()) {
      std::fprintf(stderr, "%s\n", client.status().ToString().c_str());
      std::exit(1);
    }
    std::mutex mu;
    std::condition_variable cv;
    int done = 0;
    auto on_done = [&](visa::vlm::VlmResult r) {
      std::lock_guard<std::mutex> lock(mu);
      ++done;
      if (r.status.ok()) {
        ++f.ok;
        f.latency_sum_ms += r.latency_ms;
      } else {
        ++f.failed;
      }
      cv.notify_one();
    };
    const auto t0 = Clock::now();
    int sent = 0;
    std::unique_lock<std::mutex> lock(mu);
    while (done < n) {
      // Like the worker's loop, wait for a result that came after the capacity was read, not
      // for a notification: one that arrived while this thread was submitting is not lost.
      const int seen = done;
      lock.unlock();
      int lease = std::min((*client)->FreeCapacity(), n - sent);
      for (int i = 0; i < lease; ++i, ++sent) {
        visa::vlm::VlmRequest req{std::to_string(sent),
                                  crops[static_cast<size_t>(sent) % crops.size()],
                                  "Audit the object in this crop; answer with one JSON object."};
        if (!(*client)->Submit(std::move(req), on_done).ok()) std::exit(1);
      }
      lock.lock();
      cv.wait_for(lock, std::chrono::milliseconds(50), [&] { return done != seen; });
    }
    lock.unlock();
    f.seconds = std::chrono::duration<double>(Clock::now() - t0).count();
    (*client)->Shutdown(std::chrono::seconds(5));
  }  // the simulator exits here and is waited for, so its CPU time counts
  f.cpu_seconds = cpu.Seconds();
  return f;
}

}  // namespace

int main(int argc, char** argv) {
  std::string sim_bin = VISA_SIM_BIN, json_path;
  int64_t n = 20000;
  visa::cli::FlagSet flags("vlm_client_bench",
                           "VLM client throughput against the simulator, beside the targets.",
                           "build/bench/vlm_client_bench --requests 20000 --json out.json");
  flags.Int("requests", &n, "requests of the no-latency run");
  flags.String("sim", &sim_bin, "the VLM simulator binary");
  flags.String("json", &json_path, "also write the figures to this file as JSON");
  if (int rc = flags.ParseOrExit({argv + 1, argv + argc}); rc >= 0) return rc;
  if (n < 1) return std::fprintf(stderr, "--requests: must be >= 1\n"), 2;

  std::vector<std::string> crops;
  for (int i = 0; i < 256; ++i) {
    crops.push_back(
        visa::sim::PaintCropJpeg({.cls = visa::ObjectClassAt(i % visa::kNumObjectClasses),
                                      .seed = static_cast<uint64_t>(i)}));
  }
  double load[1] = {0};
  getloadavg(load, 1);
  std::printf(
      "VLM client benchmark (client + simulator on this machine, %zu-byte JPEG crops; load "
      "average %.1f on %ld cores)\n",
      crops[0].size(), load[0], sysconf(_SC_NPROCESSORS_ONLN));
  visa::bench::Figures fig("vlm_client_bench");
  fig.Param("requests", n);
  fig.Param("load_average", load[0]);

  RunFigures fast = Run(sim_bin, {}, 32, static_cast<int>(n), crops);
  const double rps = fast.ok / fast.seconds;
  const double cpu_ms = 1000.0 * fast.cpu_seconds / std::max(1, fast.ok);
  std::printf(
      "  no latency, 32 in flight: %8.0f requests/s   (target >= 2000/s)  %s  [%d ok, %d failed]\n",
      rps, rps >= 2000 ? "PASS" : "MISS", fast.ok, fast.failed);
  std::printf(
      "    CPU per request, client + simulator: %.3f ms   (2000/s on 2 cores needs <= 1 ms)  %s\n"
      "    = %.0f requests per CPU-second; on 2 otherwise idle cores at most %.0f/s\n",
      cpu_ms, cpu_ms <= 1.0 ? "PASS" : "MISS", 1000.0 / cpu_ms, 2000.0 / cpu_ms);
  fig.Add("no latency, 32 in flight: requests/s", rps, "requests/s", 2000, ">=");
  fig.Add("no latency: CPU per request (client + simulator)", cpu_ms, "ms", 1.0, "<=");

  const int slow_n = 64 * 60;
  RunFigures slow = Run(sim_bin, {"--latency-ms", "100"}, 64, slow_n, crops);
  const double slow_rps = slow.ok / slow.seconds;
  const double share = 100.0 * slow_rps / 640.0;
  const double mean_latency = slow.latency_sum_ms / std::max(1, slow.ok);
  std::printf(
      "  100 ms latency, 64 in flight: %6.1f requests/s = %5.1f%% of ideal 640/s   "
      "(target >= 97%%)  %s  [%d ok, %d failed]\n",
      slow_rps, share, share >= 97 ? "PASS" : "MISS", slow.ok, slow.failed);
  std::printf("    mean request latency seen by the client %.2f ms (100 added by the simulator)\n",
              mean_latency);
  fig.Add("100 ms latency, 64 in flight: share of ideal 640/s", share, "%", 97, ">=");
  fig.Add("100 ms latency: mean request latency", mean_latency, "ms");
  if (!json_path.empty() && !fig.Write(json_path)) return 1;
  return 0;
}

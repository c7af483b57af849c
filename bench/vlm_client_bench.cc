// VLM client throughput against the simulator process on loopback (client and simulator share
// this machine's cores), printing each figure beside its target:
//   1. requests/s with no added latency (target >= 2,000/s);
//   2. with 100 ms latency and 64 requests in flight, the share of the ideal 640 requests/s
//      (target >= 97%).
// The feeding loop is the audit server's: lease FreeCapacity() crops, submit, wait for a done.
//
//   ./build/bench/vlm_client_bench [--requests N] [--sim PATH]
#include <chrono>
#include <condition_variable>
#include <cstdio>
#include <cstdlib>
#include <mutex>
#include <string>
#include <vector>

#include "server/vlm/vlm_client.h"
#include "tests/tooling/painted_crop.h"
#include "tests/tooling/sim_process.h"

namespace {

using Clock = std::chrono::steady_clock;

struct RunFigures {
  double seconds = 0;
  int ok = 0;
  int failed = 0;
};

RunFigures Run(const std::string& sim_bin, const std::vector<std::string>& sim_args, int limit,
               int n, const std::vector<std::string>& crops) {
  RunFigures f;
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
    (r.status.ok() ? f.ok : f.failed)++;
    cv.notify_one();
  };
  const auto t0 = Clock::now();
  int sent = 0;
  while (true) {
    int lease = std::min((*client)->FreeCapacity(), n - sent);
    for (int i = 0; i < lease; ++i, ++sent) {
      visa::vlm::VlmRequest req{std::to_string(sent),
                                crops[static_cast<size_t>(sent) % crops.size()],
                                "Audit the object in this crop; answer with one JSON object."};
      if (!(*client)->Submit(std::move(req), on_done).ok()) std::exit(1);
    }
    std::unique_lock<std::mutex> lock(mu);
    if (done >= n) break;
    cv.wait_for(lock, std::chrono::milliseconds(50));
  }
  f.seconds = std::chrono::duration<double>(Clock::now() - t0).count();
  (*client)->Shutdown(std::chrono::seconds(5));
  return f;
}

}  // namespace

int main(int argc, char** argv) {
  std::string sim_bin = VISA_SIM_BIN;
  int n = 20000;
  for (int i = 1; i + 1 < argc; i += 2) {
    std::string a = argv[i];
    if (a == "--requests") n = std::atoi(argv[i + 1]);
    if (a == "--sim") sim_bin = argv[i + 1];
  }
  std::vector<std::string> crops;
  for (int i = 0; i < 256; ++i) {
    crops.push_back(
        visa::testing::PaintCropJpeg({.cls = visa::ObjectClassAt(i % visa::kNumObjectClasses),
                                      .seed = static_cast<uint64_t>(i)}));
  }
  std::printf("VLM client benchmark (client + simulator on this machine, %zu-byte JPEG crops)\n",
              crops[0].size());

  RunFigures fast = Run(sim_bin, {}, 32, n, crops);
  const double rps = fast.ok / fast.seconds;
  std::printf(
      "  no latency, 32 in flight: %8.0f requests/s   (target >= 2000/s)  %s  [%d ok, %d failed]\n",
      rps, rps >= 2000 ? "PASS" : "MISS", fast.ok, fast.failed);

  const int slow_n = 64 * 60;
  RunFigures slow = Run(sim_bin, {"--latency-ms", "100"}, 64, slow_n, crops);
  const double slow_rps = slow.ok / slow.seconds;
  const double share = 100.0 * slow_rps / 640.0;
  std::printf(
      "  100 ms latency, 64 in flight: %6.1f requests/s = %5.1f%% of ideal 640/s   "
      "(target >= 97%%)  %s  [%d ok, %d failed]\n",
      slow_rps, share, share >= 97 ? "PASS" : "MISS", slow.ok, slow.failed);
  return 0;
}

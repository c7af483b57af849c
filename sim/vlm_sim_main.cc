// visa_vlm_sim: an OpenAI-compatible VLM simulator on loopback, for tests, benchmarks and the
// demo. See vlm_sim_server.h for the routes and the request log, vlm_sim_faults.h for faults.
#include <malloc.h>
#include <signal.h>
#include <unistd.h>

#include <cstdio>
#include <fstream>
#include <iostream>
#include <iterator>
#include <thread>

#include "cli/flags.h"
#include "sim/vlm_sim_server.h"

namespace {

using visa::sim::Fault;

struct RateFlag {
  const char* flag;
  Fault fault;
};

constexpr RateFlag kRateFlags[] = {
    {"rate-400", Fault::kHttp400},
    {"rate-429", Fault::kHttp429},
    {"rate-500", Fault::kHttp500},
    {"rate-503", Fault::kHttp503},
    {"rate-stall", Fault::kStall},
    {"rate-drop", Fault::kDrop},
    {"rate-truncated", Fault::kTruncated},
    {"rate-invalid-json", Fault::kInvalidJson},
    {"rate-wrong-types", Fault::kWrongTypes},
    {"rate-unknown-class", Fault::kUnknownClass},
    {"rate-out-of-range", Fault::kOutOfRange},
    {"rate-missing-fields", Fault::kMissingFields},
    {"rate-oversized", Fault::kOversized},
};

int Fail(const std::string& msg) {
  std::cerr << "visa_vlm_sim: " << msg << "\n";
  return 2;
}

bool InUnit(double x) { return x >= 0 && x <= 1; }

}  // namespace

int main(int argc, char** argv) {
  // Every connection thread decodes crops into buffers it frees again: with glibc's default
  // trimming, memory went back to the kernel (madvise, then a TLB shootdown on every core)
  // after nearly every request, costing more than the request. Keep it instead.
  mallopt(M_TRIM_THRESHOLD, 256 << 20);
  mallopt(M_MMAP_THRESHOLD, 16 << 20);
  visa::sim::SimOptions o;
  std::string port_file, api_key_file, latency_dist = "fixed", overload = "queue",
                                       error_shape = "new", answer_mode = "decode";
  int64_t port = 0, seed = 0, stall_ms = o.stall_ms, retry_after_s = o.retry_after_s,
          max_concurrency = 0, threads = o.threads, max_faults = -1,
          oversized_bytes = o.oversized_bytes;
  double latency_ms = 0, fenced = o.faults.fenced_rate, prose = o.faults.prose_rate;
  double rates[std::size(kRateFlags)] = {};

  visa::cli::FlagSet flags(
      "visa_vlm_sim",
      "An OpenAI-compatible VLM simulator (POST /v1/chat/completions, GET /v1/models, GET "
      "/health) that judges crops from their pixels alone (--answer-mode hash: from their bytes' "
      "hash, without decoding), with fault injection by rate.\n"
      "Draws depend only on --seed, the image bytes and how often that image arrived before.",
      "visa_vlm_sim --port 0 --port-file /tmp/sim.port --seed 7 --log /tmp/sim.jsonl "
      "--latency-ms 100 --rate-503 0.05 --rate-429 0.02");
  flags.String("host", &o.host, "address to listen on");
  flags.Int("port", &port, "port (0 = any free port)");
  flags.String("port-file", &port_file, "write the bound port here once listening");
  flags.Int("seed", &seed, "seed of every draw (answers and faults)");
  flags.String("log", &o.log_path, "JSONL request log (appended)");
  flags.String("model", &o.model, "the one model served");
  flags.String("api-key-file", &api_key_file, "require this bearer key (first line of the file)");
  flags.Double("latency-ms", &latency_ms,
               "mean latency per chat request, from its arrival (judging included)");
  flags.String("latency-dist", &latency_dist, "fixed | uniform | exponential | lognormal");
  flags.Int("stall-ms", &stall_ms, "how long a stall fault holds the answer");
  flags.Int("oversized-bytes", &oversized_bytes,
            "length of the message content of an oversized answer, bytes");
  flags.Int("retry-after-s", &retry_after_s, "Retry-After of 429 answers, seconds");
  flags.Int("max-concurrency", &max_concurrency, "chat requests served at once (0 = unlimited)");
  flags.String("overload", &overload, "beyond --max-concurrency: queue | reject (503)");
  flags.Int("threads", &threads, "connection threads (one per open connection)");
  flags.String("error-shape", &error_shape, "new ({\"error\":{...}}) | old (flat, vLLM < 0.10.1)");
  flags.String("answer-mode", &answer_mode,
               "decode (judge the decoded pixels) | hash (answer from the image bytes' hash, no "
               "decoding: a cheap simulator for benchmarks of the clients)");
  flags.Double("fenced-rate", &fenced, "share of answers in ```json fences");
  flags.Double("prose-rate", &prose, "share of answers with prose around the JSON");
  flags.Int("max-faults-per-image", &max_faults,
            "inject faults only on the first N arrivals of each image (-1 = always)");
  for (size_t i = 0; i < std::size(kRateFlags); ++i) {
    flags.Double(kRateFlags[i].flag, &rates[i],
                 std::string("rate of the '") +
                     std::string(visa::sim::FaultName(kRateFlags[i].fault)) + "' fault");
  }
  std::vector<std::string> args(argv + 1, argv + argc);
  if (int rc = flags.ParseOrExit(args); rc >= 0) return rc;

  if (port < 0 || port > 65535) return Fail("--port: must be in [0, 65535]");
  o.port = static_cast<int>(port);
  o.seed = static_cast<uint64_t>(seed);
  o.stall_ms = static_cast<int>(stall_ms);
  if (oversized_bytes < 0) return Fail("--oversized-bytes: must be >= 0");
  o.oversized_bytes = oversized_bytes;
  o.retry_after_s = static_cast<int>(retry_after_s);
  o.max_concurrency = static_cast<int>(max_concurrency);
  o.threads = static_cast<int>(threads);
  o.faults.max_faults_per_image = static_cast<int>(max_faults);
  if (latency_ms < 0) return Fail("--latency-ms: must be >= 0");
  o.faults.latency_ms = latency_ms;
  auto dist = visa::sim::LatencyDistFromName(latency_dist);
  if (!dist) return Fail("--latency-dist: expected fixed, uniform, exponential or lognormal");
  o.faults.latency_dist = *dist;
  if (overload != "queue" && overload != "reject")
    return Fail("--overload: expected queue or reject");
  o.reject_overload = overload == "reject";
  if (error_shape != "new" && error_shape != "old")
    return Fail("--error-shape: expected new or old");
  o.old_error_shape = error_shape == "old";
  if (answer_mode != "decode" && answer_mode != "hash")
    return Fail("--answer-mode: expected decode or hash");
  o.hash_answers = answer_mode == "hash";
  if (!InUnit(fenced) || !InUnit(prose) || fenced + prose > 1) {
    return Fail("--fenced-rate, --prose-rate: each in [0,1], sum at most 1");
  }
  o.faults.fenced_rate = fenced;
  o.faults.prose_rate = prose;
  double sum = 0;
  for (size_t i = 0; i < std::size(kRateFlags); ++i) {
    if (!InUnit(rates[i]))
      return Fail(std::string("--") + kRateFlags[i].flag + ": must be in [0,1]");
    o.faults.rate[static_cast<size_t>(visa::sim::FaultIndex(kRateFlags[i].fault))] = rates[i];
    sum += rates[i];
  }
  if (sum > 1 + 1e-9) return Fail("the --rate-* flags sum to more than 1");
  if (!api_key_file.empty()) {
    std::ifstream in(api_key_file);
    if (!in) return Fail("--api-key-file: cannot read " + api_key_file);
    std::getline(in, o.api_key);
    while (!o.api_key.empty() && (o.api_key.back() == '\r' || o.api_key.back() == ' '))
      o.api_key.pop_back();
    if (o.api_key.empty()) return Fail("--api-key-file: " + api_key_file + " holds no key");
  }

  // SIGTERM / SIGINT: stop serving, flush the log, exit 0 (handled on a thread of its own).
  sigset_t set;
  sigemptyset(&set);
  sigaddset(&set, SIGTERM);
  sigaddset(&set, SIGINT);
  pthread_sigmask(SIG_BLOCK, &set, nullptr);
  signal(SIGPIPE, SIG_IGN);

  visa::sim::VlmSimulator sim(o);
  visa::StatusOr<int> bound = sim.Bind();
  if (!bound.ok()) return Fail(bound.status().message());
  if (!port_file.empty()) {
    const std::string tmp = port_file + ".tmp";
    std::ofstream(tmp) << *bound << "\n";
    if (std::rename(tmp.c_str(), port_file.c_str()) != 0) {
      return Fail("--port-file: cannot write " + port_file);
    }
  }
  std::cerr << "visa_vlm_sim: serving " << o.model << " on http://" << o.host << ":" << *bound
            << "/v1\n";
  std::thread signals([&sim, set] {
    int sig = 0;
    sigwait(&set, &sig);
    sim.Stop();
    std::_Exit(0);  // every log line is already written and flushed
  });
  signals.detach();
  sim.Serve();
  return 0;
}

// Canonicalization throughput on one core: how many VLM answers per second core/canonicalize.h
// turns into audits (extraction + strict parse + every field rule), beside its target (50,000/s).
//
//   ./build/bench/canonicalize_bench [seconds per figure, default 1] [--json FILE]
//
// Answers: a typical ~600-byte Qwen answer in a ```json fence (the common case), the same as
// plain JSON, and a messy one that takes many repairs.
#include <time.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <string>

#include "bench/figures_json.h"
#include "core/canonicalize.h"

namespace {

constexpr double kTargetPerSecond = 50000;

const char* const kTypical = R"(```json
{
  "nuScenes_class": "truck",
  "class_confidence": 0.86,
  "possible_confusions": [{"class": "trailer", "confidence": 0.32}, {"class": "bus", "confidence": 0.08}],
  "subtype": "box truck",
  "attributes": {"vehicle-like": true, "large vehicle": true, "long body": true,
    "box-shaped object": true, "two-wheeler": false, "vulnerable road user": false,
    "traffic-control object": false, "construction-like object": false,
    "static obstacle": false, "thin vertical object": false},
  "motion_likelihood": 0.35,
  "visibility": "partial",
  "visual_reliability": 0.74,
  "reason": "A box-shaped cargo body on a truck chassis, cut by the crop edge."
}
```)";

const char* const kMessy = R"(Sure! Here is the audit.
```json
{"class": "Lorry", "confidence": "86%", "possible_confusions": {"Trailer": 32, "bus": null},
 "subtype": "box\ttruck", "attributes": ["Vehicle like", "LARGE VEHICLE", "long-body", "boxy"],
 "motion_likelihood": "0.35", "visibility": "partially visible", "visual_reliability": 74,
 "reason": "A large box-shaped cargo body on a truck chassis, partly cut by the crop edge."}
```
Let me know if you need anything else.)";

// CPU time of this thread: the machine may be shared, and "on one core" means per CPU-second.
double ThreadCpuSeconds() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + ts.tv_nsec * 1e-9;
}

struct Rate {
  double per_cpu_second = 0;   // answers per second of this thread's CPU time
  double per_wall_second = 0;  // answers per elapsed second (lower on a loaded machine)
};

// Runs Canonicalize on `answer` for about `seconds` of CPU time.
Rate Measure(const std::string& answer, double seconds, size_t* checksum) {
  using Clock = std::chrono::steady_clock;
  const visa::CanonicalizeOptions options;
  long n = 0;
  const auto wall_start = Clock::now();
  const double cpu_start = ThreadCpuSeconds();
  double cpu = 0;
  while (cpu < seconds) {
    for (int i = 0; i < 256; ++i) {
      visa::Canonicalized c = visa::Canonicalize(answer, "stop", options);
      *checksum += c.repairs.size() + static_cast<size_t>(c.status);
    }
    n += 256;
    cpu = ThreadCpuSeconds() - cpu_start;
  }
  const double wall = std::chrono::duration<double>(Clock::now() - wall_start).count();
  return {n / cpu, n / wall};
}

}  // namespace

int main(int argc, char** argv) {
  double seconds = 1.0;
  std::string json_path;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--help" || a == "-h") {
      std::printf("usage: canonicalize_bench [seconds per figure > 0] [--json FILE]\n");
      return 0;
    }
    if (a == "--json" && i + 1 < argc) {
      json_path = argv[++i];
    } else {
      seconds = std::atof(a.c_str());
    }
  }
  if (!(seconds > 0)) {
    std::fprintf(stderr, "usage: canonicalize_bench [seconds per figure > 0] [--json FILE]\n");
    return 2;
  }
  visa::bench::Figures figures("canonicalize_bench");
  const std::string typical = kTypical;
  const std::string plain = typical.substr(8, typical.size() - 12);  // without the fence
  const std::string messy = kMessy;
  struct Row {
    const char* name;
    const std::string& answer;
  } rows[] = {{"typical answer, ```json fence", typical},
              {"same answer, plain JSON", plain},
              {"messy answer, many repairs", messy}};
  size_t checksum = 0;
  std::printf("canonicalize: VLM answers per second on one core (CPU time of one thread)\n");
  int below = 0;
  for (const Row& r : rows) {
    visa::Canonicalized c = visa::Canonicalize(r.answer, "stop");
    const Rate rate = Measure(r.answer, seconds, &checksum);
    const bool ok = rate.per_cpu_second >= kTargetPerSecond;
    below += ok ? 0 : 1;
    figures.Add(std::string(r.name) + ", answers per CPU-second", rate.per_cpu_second, "answers/s",
                kTargetPerSecond, ">=");
    std::printf(
        "  %-30s %4zu bytes  %8.0f /s   target >= %.0f /s  %-7s  (wall %.0f /s; %s, %zu repairs)\n",
        r.name, r.answer.size(), rate.per_cpu_second, kTargetPerSecond, ok ? "MET" : "NOT MET",
        rate.per_wall_second, std::string(visa::AuditStatusName(c.status)).c_str(),
        c.repairs.size());
  }
  std::printf("(checksum %zu)\n", checksum);
  if (!json_path.empty() && !figures.Write(json_path)) return 2;
  return below == 0 ? 0 : 1;
}

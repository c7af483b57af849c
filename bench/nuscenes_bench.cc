// nuScenes benchmark: the reader, the geometry pass and the image pass, each figure
// printed beside its target.
//   build/bench/nuscenes_bench [--data DIR] [--keep]
// The tables of a training-split-sized synthetic dataset (700 scenes, 28,000 samples, about
// 1,000,000 boxes) are generated into DIR (a temporary directory unless given; reused when it
// already holds them), in a child process so that the reader's peak memory is its own.
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <set>
#include <string>

#include "extract/crop_extractor.h"
#include "cli/flags.h"
#include "nuscenes/reader.h"
#include "nuscenes/selection.h"
#include "nuscenes/splits.h"
#include "tests/tooling/subprocess.h"
#include "sim/synthetic_dataset.h"

namespace {

using Clock = std::chrono::steady_clock;

double Seconds(Clock::time_point a) {
  return std::chrono::duration<double>(Clock::now() - a).count();
}

// Peak resident set of this process, MB.
double PeakRssMb() {
  std::ifstream in("/proc/self/status");
  std::string line;
  while (std::getline(in, line)) {
    if (line.rfind("VmHWM:", 0) == 0) return std::stod(line.substr(6)) / 1024.0;
  }
  return -1;
}

double CpuSeconds() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return u.ru_utime.tv_sec + u.ru_utime.tv_usec / 1e6 + u.ru_stime.tv_sec +
         u.ru_stime.tv_usec / 1e6;
}

bool GenerateInChild(const visa::sim::GeneratorOptions& o) {
  pid_t pid = fork();
  if (pid == 0) {
    auto s = visa::sim::GenerateDataset(o);
    if (!s.ok()) std::fprintf(stderr, "generate: %s\n", s.status().ToString().c_str());
    _exit(s.ok() ? 0 : 1);
  }
  int status = 0;
  waitpid(pid, &status, 0);
  return WIFEXITED(status) && WEXITSTATUS(status) == 0;
}

void Row(const char* what, double value, const char* unit, const char* target, bool ok) {
  std::printf("%-44s %12.2f %-10s target %-14s %s\n", what, value, unit, target,
              ok ? "ok" : "MISSED");
}

}  // namespace

int main(int argc, char** argv) {
  std::string data;
  bool keep = false;
  visa::cli::FlagSet flags("nuscenes_bench",
                           "Reader, geometry pass and image pass, beside targets.",
                           "build/bench/nuscenes_bench --data /tmp/nus-train-size");
  flags.String("data", &data, "where the generated training-split-sized tables go (reused)");
  flags.Bool("keep", &keep, "keep the generated data");
  if (int rc = flags.ParseOrExit(std::vector<std::string>(argv + 1, argv + argc)); rc >= 0) {
    return rc;
  }
  const bool temp = data.empty();
  if (temp) data = visa::testing::MakeTempDir("nuscenes-bench");
  if (!std::filesystem::exists(data + "/v1.0-trainval/sample_annotation.json")) {
    visa::sim::GeneratorOptions g;
    g.out = data;
    g.scenes = 700;
    g.samples_per_scene = 40;
    g.objects_per_scene = 80;
    g.seed = 1;
    g.images = g.occupancy = false;
    auto t = Clock::now();
    std::fprintf(stderr, "generating the tables of 700 scenes x 40 samples into %s ...\n",
                 data.c_str());
    if (!GenerateInChild(g)) return 1;
    std::fprintf(stderr, "generated in %.1f s\n", Seconds(t));
  }
  std::printf(
      "nuScenes benchmark. CPU figures are what one core spends (the fair measure on a "
      "shared machine); wall figures include waiting for the CPU.\n");
  // Reader.
  auto t0 = Clock::now();
  const double c0 = CpuSeconds();
  visa::nuscenes::LoadOptions lo(data, "v1.0-trainval");
  lo.scene_names = *visa::nuscenes::SplitScenes("train", "v1.0-trainval");
  lo.skip_missing_scenes = true;
  auto ds = visa::nuscenes::LoadDataset(lo);
  if (!ds.ok()) {
    std::fprintf(stderr, "%s\n", ds.status().ToString().c_str());
    return 1;
  }
  const double load_s = Seconds(t0), load_cpu = CpuSeconds() - c0;
  const double peak = PeakRssMb();
  const auto& d = **ds;
  const double ann_mb =
      std::filesystem::file_size(data + "/v1.0-trainval/sample_annotation.json") / 1048576.0;
  std::printf(
      "dataset: %zu scenes, %zu samples, %zu boxes, %zu instances; "
      "sample_annotation.json %.0f MB\n",
      d.scenes().size(), d.samples().size(), d.annotations().size(), d.instances().size(), ann_mb);
  Row("reader: load all tables, wall (s)", load_s, "s", "(reported)", true);
  Row("reader: load all tables, CPU (s)", load_cpu, "s", "(reported)", true);
  Row("reader: peak memory (whole process)", peak, "MB", "<= 1024 MB", peak <= 1024);
  // Geometry pass.
  auto t1 = Clock::now();
  const double c1 = CpuSeconds();
  auto plan = visa::nuscenes::PlanCrops(d, visa::nuscenes::SelectOptions());
  const double geo_s = Seconds(t1), geo_cpu = CpuSeconds() - c1;
  std::printf("geometry: %zu boxes x 6 cameras -> %zu crops planned\n", d.annotations().size(),
              plan.size());
  Row("geometry pass, whole split, wall (s)", geo_s, "s", "(reported)", true);
  Row("geometry pass, whole split, one core CPU (s)", geo_cpu, "s", "<= 60 s", geo_cpu <= 60);
  Row("geometry: boxes per CPU second", d.annotations().size() / geo_cpu, "boxes/s", "(reported)",
      true);
  if (temp && !keep) std::filesystem::remove_all(data);

  // Image pass: a small dataset with images, one extraction thread.
  const std::string img_root = visa::testing::MakeTempDir("nuscenes-bench-img");
  visa::sim::GeneratorOptions g;
  g.out = img_root;
  g.scenes = 2;
  g.samples_per_scene = 12;
  g.seed = 3;
  g.occupancy = false;
  if (!GenerateInChild(g)) return 1;
  auto small = visa::nuscenes::LoadDataset({img_root, "v1.0-trainval"});
  if (!small.ok()) return 1;
  auto small_plan = visa::nuscenes::PlanCrops(**small, visa::nuscenes::SelectOptions());
  visa::extract::ExtractOptions eo;
  eo.out = img_root + "/out";
  eo.threads = 1;
  auto t2 = Clock::now();
  const double c2 = CpuSeconds();
  auto st = visa::extract::ExtractCrops(**small, small_plan, eo, nullptr);
  const double img_s = Seconds(t2), img_cpu = CpuSeconds() - c2;
  if (!st.ok()) {
    std::fprintf(stderr, "%s\n", st.status().ToString().c_str());
    return 1;
  }
  std::printf("image pass: %lld source images decoded, %lld crops written\n",
              static_cast<long long>(st->images), static_cast<long long>(st->written));
  const double rate = st->images / std::max(img_cpu, 1e-9);
  Row("image pass: source images / s / core", rate, "img/s", ">= 60", rate >= 60);
  Row("image pass: source images / s, wall, 1 thread", st->images / img_s, "img/s", "(reported)",
      true);
  std::filesystem::remove_all(img_root);
  return 0;
}

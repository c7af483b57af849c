// Trainer benchmark: grounding plus the three VISA losses and their sparse gradient
// for one Occ3D frame (200 x 200 x 16 voxels, 18 logit channels, float, channels last) with 60
// audited boxes of realistic sizes, on one core. Prints each figure beside its target.
//
//   ./build/bench/trainer_bench [--boxes 60] [--iters 60] [--channels-first] [--json FILE]
//                               [--dump DIR]
//
// --channels-first reads the same logits laid out (C, X, Y, Z), as a PyTorch ce_input is (the
// layout python_visa_loss_bench passes): each voxel's 18 logits then lie 18 cache lines apart.
//
// --dump writes the frame (labels, logits, boxes, audits) and the C++ result (losses, sparse
// gradient) to DIR, for bench/baselines/visa_numpy.py to recompute and compare.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <map>
#include <random>
#include <vector>

#include <sys/resource.h>

#include <nlohmann/json.hpp>

#include "bench/figures_json.h"
#include "cli/flags.h"
#include "trainer/fast_exp.h"
#include "trainer/visa_frame.h"
#include "trainer/visa_options_json.h"

namespace {

using visa::ObjectClass;
using namespace visa::trainer;

struct Shape {
  ObjectClass cls;
  double w, l, h;
};

template <typename T>
bool WriteRaw(const std::string& path, const std::vector<T>& v) {
  std::ofstream out(path, std::ios::binary);
  out.write(reinterpret_cast<const char*>(v.data()),
            static_cast<std::streamsize>(v.size() * sizeof(T)));
  return static_cast<bool>(out);
}

// The frame and the C++ result, for the numpy baseline (bench/baselines/visa_numpy.py).
bool Dump(const std::string& dir, const Frame& frame,
          const std::map<std::string, visa::AuditRecord>& bank, const std::vector<uint8_t>& labels,
          const std::vector<float>& logits, int classes, const FrameResult& r) {
  std::filesystem::create_directories(dir);
  nlohmann::json j;
  j["grid"] = {
      {"dims", {200, 200, 16}}, {"min", {-40.0, -40.0, -1.0}}, {"voxel_size", {0.4, 0.4, 0.4}}};
  j["classes"] = classes;
  const VisaOptions o;  // the bench runs the defaults
  for (int c = 0; c < visa::kNumObjectClasses; ++c) {
    const auto& row = o.matrix.Row(visa::ObjectClassAt(c));
    j["matrix"].push_back(std::vector<int>(row.begin(), row.end()));
  }
  j["options"] = VisaOptionsToJson(o);
  j["scene_token"] = frame.scene_token;
  j["sample_token"] = frame.sample_token;
  j["frame_index"] = frame.frame_index;
  for (const FrameBox& b : frame.boxes) {
    Eigen::Matrix3d rot = b.box.rotation.normalized().toRotationMatrix();
    std::vector<double> rm(rot.data(), rot.data() + 9);  // column-major
    const visa::AuditRecord& a = bank.at(b.instance_token);
    nlohmann::json conf = nlohmann::json::array();
    for (const visa::Confusion& c : a.audit.confusions.value_or(std::vector<visa::Confusion>{})) {
      conf.push_back({visa::Index(c.cls), c.confidence});
    }
    std::vector<int> attrs(a.audit.attributes->begin(), a.audit.attributes->end());
    j["boxes"].push_back({{"instance_token", b.instance_token},
                          {"box_index", b.box_index},
                          {"cls", visa::Index(b.cls)},
                          {"center", {b.box.center.x(), b.box.center.y(), b.box.center.z()}},
                          {"size", {b.box.size.x(), b.box.size.y(), b.box.size.z()}},
                          {"rotation_colmajor", rm},
                          {"audit",
                           {{"cls", visa::Index(*a.audit.cls)},
                            {"confidence", *a.audit.confidence},
                            {"reliability", *a.audit.reliability},
                            {"confusions", conf},
                            {"attributes", attrs}}}});
  }
  j["result"] = {{"tax", r.losses.tax},
                 {"attr", r.losses.attr},
                 {"graph", r.losses.graph},
                 {"total", r.losses.total},
                 {"tax_boxes", r.losses.tax_boxes},
                 {"attr_boxes", r.losses.attr_boxes},
                 {"graph_nodes", r.losses.graph_nodes},
                 {"positive_edges", r.losses.positive_edges},
                 {"negative_edges", r.losses.negative_edges},
                 {"grad_voxels", r.grad.voxels.size()}};
  std::ofstream(dir + "/frame.json") << j.dump(1) << "\n";
  return WriteRaw(dir + "/labels.u8", labels) && WriteRaw(dir + "/logits.f32", logits) &&
         WriteRaw(dir + "/grad_voxels.i64", r.grad.voxels) &&
         WriteRaw(dir + "/grad_values.f64", r.grad.values);
}

}  // namespace

int main(int argc, char** argv) {
  int64_t boxes = 60, iters = 60;
  bool channels_first = false;
  std::string json_path, dump_dir;
  visa::cli::FlagSet flags("trainer_bench",
                           "Grounding + the three VISA losses + gradient for one 200x200x16 frame.",
                           "build/bench/trainer_bench --boxes 60 --json trainer.json");
  flags.Int("boxes", &boxes, "audited boxes in the frame");
  flags.Int("iters", &iters, "timed calls (the p50 is reported)");
  flags.Bool("channels-first", &channels_first, "read the logits laid out (C, X, Y, Z)");
  flags.String("json", &json_path, "also write the figures here as JSON (bench/run's schema)");
  flags.String("dump", &dump_dir, "write the frame and the C++ result here (numpy baseline)");
  if (int rc = flags.ParseOrExit(std::vector<std::string>(argv + 1, argv + argc)); rc >= 0) {
    return rc;
  }
  if (boxes < 1 || iters < 1) {
    std::fprintf(stderr, "trainer_bench: --boxes and --iters must be >= 1\n");
    return 2;
  }
  const GridSpec& grid = Occ3dGrid();
  const int kClasses = 18, kBoxes = static_cast<int>(boxes);
  std::mt19937 gen(1);
  std::uniform_real_distribution<double> pos(-36, 36), yaw(-3.14159, 3.14159);
  std::normal_distribution<float> logit(0, 2);
  std::vector<uint8_t> labels(grid.VoxelCount(), visa::kOccupancyFree);
  // Ground everywhere at z index 1, objects above it.
  for (int i = 0; i < 200; ++i)
    for (int j = 0; j < 200; ++j) labels[grid.Flat(i, j, 1)] = 11;
  const Shape shapes[] = {
      {ObjectClass::kCar, 1.9, 4.6, 1.7},         {ObjectClass::kTruck, 2.5, 7.5, 3.0},
      {ObjectClass::kBus, 2.9, 11.0, 3.4},        {ObjectClass::kPedestrian, 0.7, 0.7, 1.8},
      {ObjectClass::kTrafficCone, 0.4, 0.4, 1.0}, {ObjectClass::kBarrier, 2.4, 0.6, 1.0}};
  Frame frame;
  frame.scene_token = "bench-scene";
  frame.sample_token = "bench-sample";
  frame.frame_index = 0;
  std::map<std::string, visa::AuditRecord> bank;
  for (int b = 0; b < kBoxes; ++b) {
    const Shape& s = shapes[b % 6];
    FrameBox fb;
    fb.instance_token = "inst-" + std::to_string(b);
    fb.box_index = b;
    fb.cls = s.cls;
    fb.box.center = {pos(gen), pos(gen), -0.2 + s.h / 2};
    fb.box.size = {s.w, s.l, s.h};
    fb.box.rotation = Eigen::AngleAxisd(yaw(gen), Eigen::Vector3d::UnitZ());
    // Paint the object's voxels (the box itself, as a labeler would).
    Eigen::Vector3d lo, hi;
    fb.box.Bounds(&lo, &hi);
    for (int i = 0; i < 200; ++i) {
      double x = grid.VoxelCenter(i, 0, 0).x();
      if (x < lo.x() || x > hi.x()) continue;
      for (int j = 0; j < 200; ++j) {
        double y = grid.VoxelCenter(0, j, 0).y();
        if (y < lo.y() || y > hi.y()) continue;
        for (int k = 0; k < 16; ++k) {
          if (fb.box.Contains(grid.VoxelCenter(i, j, k))) {
            labels[grid.Flat(i, j, k)] = visa::OccupancyLabel(s.cls);
          }
        }
      }
    }
    visa::AuditRecord r;
    r.crop.audit_key = fb.instance_token;
    r.status = visa::AuditStatus::kValid;
    r.audit.cls = s.cls;
    r.audit.confidence = 0.8;
    r.audit.reliability = 0.7;
    r.audit.confusions = std::vector<visa::Confusion>{{ObjectClass::kTruck, 0.2}};
    r.audit.attributes = visa::DefaultAttributeMatrix().Row(s.cls);
    bank[r.key()] = r;
    frame.boxes.push_back(fb);
  }
  std::vector<float> logits(grid.VoxelCount() * kClasses);
  for (float& z : logits) z = logit(gen);
  AuditLookup lookup = [&](const std::string& k) -> const visa::AuditRecord* {
    auto it = bank.find(k);
    return it == bank.end() ? nullptr : &it->second;
  };
  std::vector<float> first;  // the same values, (C, X, Y, Z)
  if (channels_first) {
    first.resize(logits.size());
    const int64_t nv = grid.VoxelCount();
    for (int64_t v = 0; v < nv; ++v)
      for (int c = 0; c < kClasses; ++c) first[c * nv + v] = logits[v * kClasses + c];
  }
  LogitsView view = channels_first
                        ? LogitsView::ChannelsFirst(first.data(), grid.VoxelCount(), kClasses)
                        : LogitsView::ChannelsLast(logits.data(), grid.VoxelCount(), kClasses);
  VisaOptions o;

  // Wall time, and this thread's CPU time (time on a core: what the target is about, and what
  // stays meaningful when other processes share the machine).
  auto cpu_ms = [] {
    timespec ts;
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
    return ts.tv_sec * 1e3 + ts.tv_nsec * 1e-6;
  };
  // Minor page faults of this thread: fresh memory costs ~10 us a page on a virtual machine.
  auto faults = [] {
    rusage u;
    getrusage(RUSAGE_THREAD, &u);
    return static_cast<double>(u.ru_minflt);
  };
  std::vector<double> ms, cpu, fault_count;
  // One result reused from call to call, as a training loop (and VisaLoss) keeps it.
  FrameResult last;
  for (int64_t it = 0; it < iters; ++it) {
    auto t0 = std::chrono::steady_clock::now();
    double c0 = cpu_ms(), f0 = faults();
    visa::Status st = ComputeVisaFrameInto(frame, grid, labels, view, lookup, o, nullptr,
                                           /*gradient_values=*/true, &last);
    cpu.push_back(cpu_ms() - c0);
    fault_count.push_back(faults() - f0);
    auto t1 = std::chrono::steady_clock::now();
    if (!st.ok()) {
      std::fprintf(stderr, "trainer_bench: %s\n", st.ToString().c_str());
      return 1;
    }
    ms.push_back(std::chrono::duration<double, std::milli>(t1 - t0).count());
  }
  std::sort(ms.begin(), ms.end());
  std::sort(cpu.begin(), cpu.end());
  std::sort(fault_count.begin(), fault_count.end());
  size_t voxels = last.grad.voxels.size();
  int grounded = 0;
  for (const FrameBoxReport& b : last.boxes) grounded += b.n_inst > 0;
  std::printf(
      "trainer_bench: 200x200x16 frame, logits %s, %d boxes (%d grounded; %d tax, %d attr, %d "
      "graph nodes, %d edges), %zu voxels with gradient\n",
      channels_first ? "(C, X, Y, Z)" : "(X, Y, Z, C)", kBoxes, grounded, last.losses.tax_boxes,
      last.losses.attr_boxes, last.losses.graph_nodes,
      last.losses.positive_edges + last.losses.negative_edges, voxels);
  double best = ms.front(), p50 = ms[ms.size() / 2], p90 = ms[ms.size() * 9 / 10];
  double load = 0;
  if (std::FILE* f = std::fopen("/proc/loadavg", "r")) {
    if (std::fscanf(f, "%lf", &load) != 1) load = 0;
    std::fclose(f);
  }
  double cpu50 = cpu[cpu.size() / 2];
  // The floor under the frame: what any implementation of these losses does with the same
  // voxels, without grounding or any loss: gather the logits of every voxel with gradient
  // (random reads of 18 floats), one exp each (the softmax), and write a fresh gradient of the
  // same size (new memory, as each frame's result is).
  std::vector<double> floor_cpu;
  {
    std::vector<double> rows(voxels * kClasses);
    for (int64_t it = 0; it < iters; ++it) {
      double c0 = cpu_ms();
      view.Gather(last.grad.voxels.data(), static_cast<int>(voxels), rows.data());
      ExpInPlace(rows.data(), rows.size());
      std::vector<double> out(rows.begin(), rows.end());
      floor_cpu.push_back(cpu_ms() - c0);
      if (out[out.size() / 2] < 0) std::printf("?");  // keeps `out` from being optimized away
    }
    std::sort(floor_cpu.begin(), floor_cpu.end());
  }
  const double floor50 = floor_cpu[floor_cpu.size() / 2];
  std::printf(
      "grounding + 3 losses + gradient, one core: CPU time p50 %.3f ms   target <= 3 ms   "
      "%s   floor %.3f ms (gather the %zu voxels' logits, one exp each, write the gradient)\n",
      cpu50, cpu50 <= 3.0 ? "OK" : "MISSED", floor50, voxels);
  std::printf(
      "  wall time p50 %.3f ms (best %.3f, p90 %.3f); page faults per call p50 %.0f   [load "
      "average %.2f]\n",
      p50, best, p90, fault_count[fault_count.size() / 2], load);
  if (!dump_dir.empty() && !Dump(dump_dir, frame, bank, labels, logits, kClasses, last)) {
    std::fprintf(stderr, "trainer_bench: cannot write %s\n", dump_dir.c_str());
    return 1;
  }
  if (!json_path.empty()) {
    visa::bench::Figures f("trainer_bench");
    f.Add("grounding + 3 losses + gradient, CPU time p50", cpu50, "ms", 3.0, "<=");
    f.Add("grounding + 3 losses + gradient, wall time p50", p50, "ms");
    f.Add("frames per CPU-second", 1000.0 / cpu50, "frames/s");
    f.Add("floor: gather the touched logits, one exp each, write the gradient, CPU time p50",
          floor50, "ms");
    f.Param("boxes", kBoxes);
    f.Param("channels_first", channels_first ? 1 : 0);
    f.Param("grounded", grounded);
    f.Param("grad_voxels", voxels);
    f.Param("load_average", load);
    if (!f.Write(json_path)) return 1;
  }
  return 0;
}

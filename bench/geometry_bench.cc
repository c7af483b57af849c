// The extraction geometry on its own (compared in bench/run): for every box of every sample and
// each of the six cameras, the devkit method of nuscenes/geometry.h (global -> ego ->
// camera, corners, projection, tight box, visible corners), as `visa extract` runs it
// (selection.cc's SampleViews), on a synthetic dataset's tables. Prints box-camera pairs per
// CPU-second.
//
//   build/bench/geometry_bench [--scenes 10] [--json FILE] [--dump DIR]
//
// --dump writes every pair's inputs and the C++ outputs as float64 rows (inputs.f64: 35 values,
// outputs.f64: 7 values, columns in meta.json) for bench/baselines/geometry_numpy.py.
#include <time.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <limits>
#include <vector>

#include <nlohmann/json.hpp>

#include "bench/figures_json.h"
#include "cli/flags.h"
#include "nuscenes/geometry.h"
#include "nuscenes/reader.h"
#include "tests/tooling/subprocess.h"
#include "sim/synthetic_dataset.h"

namespace {

using namespace visa::nuscenes;

double CpuSeconds() {
  timespec ts{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + ts.tv_nsec * 1e-9;
}

void PutQuat(const Eigen::Quaterniond& q, std::vector<double>* row) {
  row->insert(row->end(), {q.w(), q.x(), q.y(), q.z()});
}
void PutVec(const Eigen::Vector3d& v, std::vector<double>* row) {
  row->insert(row->end(), {v.x(), v.y(), v.z()});
}

// One pass over every (sample, camera, box): the number of pairs and a checksum that keeps the
// work from being optimized away.
int64_t Pass(const Dataset& ds, double* checksum) {
  int64_t pairs = 0;
  for (const Sample& s : ds.samples()) {
    for (int sd : s.cameras) {
      if (sd < 0) continue;
      const SampleData& data = ds.data(sd);
      const Eigen::Matrix3d& k = ds.CalibrationOf(sd).intrinsic;
      for (int a : s.annotations) {
        CameraView v = ProjectBox(ds.BoxInSensor(a, sd), k, data.width, data.height);
        *checksum += v.visible_corners + (v.tight ? v.tight->x1 : 0);
        ++pairs;
      }
    }
  }
  return pairs;
}

bool Dump(const Dataset& ds, const std::string& dir) {
  std::filesystem::create_directories(dir);
  std::ofstream in(dir + "/inputs.f64", std::ios::binary),
      out(dir + "/outputs.f64", std::ios::binary);
  const double nan = std::numeric_limits<double>::quiet_NaN();
  int64_t rows = 0;
  std::vector<double> row, res;
  for (const Sample& s : ds.samples()) {
    for (int sd : s.cameras) {
      if (sd < 0) continue;
      const SampleData& data = ds.data(sd);
      const CalibratedSensor& cal = ds.CalibrationOf(sd);
      const Pose& ego = ds.EgoPoseOf(sd);
      for (int a : s.annotations) {
        const Box3D g = ds.AnnotationBox(a);
        row.clear();
        PutVec(g.center, &row);
        PutVec(g.size, &row);
        PutQuat(g.orientation, &row);
        PutQuat(ego.rotation, &row);
        PutVec(ego.translation, &row);
        PutQuat(cal.sensor_to_ego.rotation, &row);
        PutVec(cal.sensor_to_ego.translation, &row);
        for (int r = 0; r < 3; ++r) {
          for (int c = 0; c < 3; ++c) row.push_back(cal.intrinsic(r, c));
        }
        row.insert(row.end(), {static_cast<double>(data.width), static_cast<double>(data.height)});
        CameraView v = ProjectBox(ds.BoxInSensor(a, sd), cal.intrinsic, data.width, data.height);
        res = {v.tight ? 1.0 : 0.0,
               v.tight ? v.tight->x0 : nan,
               v.tight ? v.tight->y0 : nan,
               v.tight ? v.tight->x1 : nan,
               v.tight ? v.tight->y1 : nan,
               static_cast<double>(v.visible_corners),
               v.depth};
        in.write(reinterpret_cast<const char*>(row.data()),
                 static_cast<std::streamsize>(row.size() * sizeof(double)));
        out.write(reinterpret_cast<const char*>(res.data()),
                  static_cast<std::streamsize>(res.size() * sizeof(double)));
        ++rows;
      }
    }
  }
  nlohmann::json meta = {
      {"rows", rows},
      {"inputs",
       {"box_cx", "box_cy", "box_cz", "box_w",  "box_l",  "box_h",  "box_qw", "box_qx", "box_qy",
        "box_qz", "ego_qw", "ego_qx", "ego_qy", "ego_qz", "ego_tx", "ego_ty", "ego_tz", "cam_qw",
        "cam_qx", "cam_qy", "cam_qz", "cam_tx", "cam_ty", "cam_tz", "k00",    "k01",    "k02",
        "k10",    "k11",    "k12",    "k20",    "k21",    "k22",    "width",  "height"}},
      {"outputs", {"has_tight", "x0", "y0", "x1", "y1", "visible_corners", "depth"}}};
  std::ofstream(dir + "/meta.json") << meta.dump(1) << "\n";
  return static_cast<bool>(in) && static_cast<bool>(out);
}

}  // namespace

int main(int argc, char** argv) {
  int64_t scenes = 10, repeats = 5;
  std::string json_path, dump_dir;
  visa::cli::FlagSet flags("geometry_bench",
                           "Projection, tight box and visible corners of every box in every "
                           "camera (the devkit method), pairs per CPU-second.",
                           "build/bench/geometry_bench --scenes 10 --dump /tmp/geo");
  flags.Int("scenes", &scenes, "scenes of 40 samples and 80 objects each");
  flags.Int("repeats", &repeats, "timed passes over the dataset (the best is reported)");
  flags.String("json", &json_path, "also write the figures here as JSON (bench/run's schema)");
  flags.String("dump", &dump_dir, "write every pair's inputs and outputs here (numpy baseline)");
  if (int rc = flags.ParseOrExit(std::vector<std::string>(argv + 1, argv + argc)); rc >= 0) {
    return rc;
  }
  if (scenes < 1 || repeats < 1) {
    std::fprintf(stderr, "geometry_bench: --scenes and --repeats must be >= 1\n");
    return 2;
  }
  const std::string root = visa::testing::MakeTempDir("geometry-bench");
  visa::sim::GeneratorOptions g;
  g.out = root;
  g.scenes = static_cast<int>(scenes);
  g.samples_per_scene = 40;
  g.objects_per_scene = 80;
  g.images = g.occupancy = false;
  auto gen = visa::sim::GenerateDataset(g);
  if (!gen.ok()) {
    std::fprintf(stderr, "geometry_bench: %s\n", gen.status().ToString().c_str());
    return 1;
  }
  auto ds = LoadDataset({root, "v1.0-trainval"});
  std::filesystem::remove_all(root);
  if (!ds.ok()) {
    std::fprintf(stderr, "geometry_bench: %s\n", ds.status().ToString().c_str());
    return 1;
  }
  double checksum = 0, best = 1e300;
  int64_t pairs = 0;
  for (int64_t r = 0; r < repeats; ++r) {
    const double c0 = CpuSeconds();
    pairs = Pass(**ds, &checksum);
    best = std::min(best, CpuSeconds() - c0);
  }
  const double rate = pairs / std::max(best, 1e-9);
  std::printf(
      "geometry_bench: %zu samples, %zu boxes, %lld box-camera pairs; best of %lld passes %.3f s "
      "CPU\n",
      (*ds)->samples().size(), (*ds)->annotations().size(), static_cast<long long>(pairs),
      static_cast<long long>(repeats), best);
  std::printf(
      "  projection + tight box + visible corners: %10.0f pairs per CPU-second  "
      "(reported)   (checksum %.0f)\n",
      rate, checksum);
  if (!dump_dir.empty() && !Dump(**ds, dump_dir)) {
    std::fprintf(stderr, "geometry_bench: cannot write %s\n", dump_dir.c_str());
    return 1;
  }
  if (!json_path.empty()) {
    visa::bench::Figures f("geometry_bench");
    f.Add("box-camera pairs per CPU-second", rate, "pairs/s");
    f.Add("boxes (6 cameras each) per CPU-second", rate / 6, "boxes/s");
    f.Param("pairs", pairs);
    f.Param("boxes", static_cast<int64_t>((*ds)->annotations().size()));
    if (!f.Write(json_path)) return 1;
  }
  return 0;
}

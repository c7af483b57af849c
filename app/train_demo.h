// The trainer demo: a tiny per-voxel head trained on a nuScenes-format dataset with Occ3D
// labels, with and without VISA, then evaluated (Occ3D protocol) and printed as the paper's
// table. It shows that training runs, the losses fall and the metrics come out; it claims no
// improvement it did not measure.
//
// What is simulated, and said so in the output: the head's input. There is no camera backbone
// here, so each voxel's feature is a fixed embedding of its true label plus Gaussian noise
// (confusable classes share most of their embedding), and the head is a linear softmax
// classifier over the 18 occupancy values. Audits come from a JSONL export when given;
// otherwise a synthetic teacher writes one per instance (right with probability
// teacher_accuracy, else a confusable class; confidence and reliability lower when wrong),
// read back through the JSONL fetcher like a real export.
//
//   DemoOptions o;  o.dataroot = dir;  o.version = "v1.0-trainval";
//   StatusOr<DemoReport> r = RunTrainDemo(o, std::cout);
//
// Errors: those of the dataset, label and audit readers (naming the file). Not thread safe.
#ifndef VISA_APP_TRAIN_DEMO_H_
#define VISA_APP_TRAIN_DEMO_H_

#include <cstdint>
#include <ostream>
#include <string>
#include <vector>

#include "core/status.h"
#include "trainer/occupancy_metrics.h"
#include "trainer/visa_options.h"

namespace visa::app {

struct DemoOptions {
  std::string dataroot;  // nuScenes tables in <dataroot>/<version>/
  std::string version = "v1.0-trainval";
  std::string gts;             // Occ3D gts/ directory; default <dataroot>/gts
  std::string audits_jsonl;    // "" = synthetic teacher audits
  std::string tracks;          // a tracking file whose boxes replace the annotations ("" = none)
  std::string work_dir;        // where the synthetic audits are written
  double val_fraction = 0.25;  // last scenes held out for evaluation
  int epochs = 4;
  int feature_dim = 16;
  double feature_noise = 0.9;
  double learning_rate = 0.5;
  int free_voxels_per_frame = 20000;  // sampled free voxels in the occupancy loss
  double teacher_accuracy = 0.85;
  uint64_t seed = 1;
  trainer::VisaOptions visa;  // the VISA run's options
};

struct DemoRun {
  std::string name;
  std::vector<double> occ_loss;   // per epoch, mean over frames
  std::vector<double> visa_loss;  // per epoch (0 for the baseline)
  trainer::OccupancyMetrics metrics;
};

struct DemoReport {
  int train_frames = 0, val_frames = 0, audits = 0;
  DemoRun baseline, visa;
};

StatusOr<DemoReport> RunTrainDemo(const DemoOptions& o, std::ostream& log);

}  // namespace visa::app

#endif  // VISA_APP_TRAIN_DEMO_H_

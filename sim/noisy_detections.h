// A deterministic noisy detector for the synthetic dataset: the ground-truth boxes of a
// dataset's samples, spoiled as a real detector spoils them, written as a nuScenes detection
// submission (tracks/submission.h). Each kind of error has its own rate:
//   centre_sigma_m    N(0, s) on x and y of each centre (z: s / 2)
//   size_sigma        each extent times (1 + N(0, s)), at least 5 cm
//   yaw_sigma_rad     N(0, s) added to the heading
//   velocity_sigma    N(0, s) m/s on vx and vy of the velocity (the devkit's: centre difference
//                     over the neighbouring boxes of the track)
//   miss_rate         a box is not detected with this probability
//   false_positives   mean false boxes per sample (Poisson), of a uniform class and its typical
//                     size, uniformly within 40 m of the ego
//   confusion_rate    a detected box gets a neighbouring class (car <-> truck, bus -> truck,
//                     trailer -> truck, construction_vehicle -> truck, bicycle <-> motorcycle,
//                     pedestrian -> bicycle, barrier <-> traffic_cone) with this probability
// Scores: a true box 0.95 - 0.3 x (its centre error / 2 m) + N(0, 0.05), a false one U(0.05,
// 0.5), both clipped to [0.01, 1]. Deterministic: each sample draws from its own stream,
// seeded by the seed and the sample token, so a sample's detections do not depend on the
// other samples loaded.
//
//   NoiseOptions o;  o.centre_sigma_m = 0.3;  o.miss_rate = 0.1;
//   tracks::Submission d = NoisyDetections(*dataset, o, &stats);
//
// Thread safety: a function of its arguments.
#ifndef VISA_SIM_NOISY_DETECTIONS_H_
#define VISA_SIM_NOISY_DETECTIONS_H_

#include <cstdint>

#include "nuscenes/dataset.h"
#include "tracks/submission.h"

namespace visa::sim {

struct NoiseOptions {
  double centre_sigma_m = 0;
  double size_sigma = 0;
  double yaw_sigma_rad = 0;
  double velocity_sigma = 0;
  double miss_rate = 0;
  double false_positives = 0;
  double confusion_rate = 0;
  uint64_t seed = 1;
};

struct NoiseStats {
  int64_t ground_truth = 0;  // audited-class boxes
  int64_t missed = 0;
  int64_t confused = 0;
  int64_t false_positives = 0;
  int64_t detections = 0;  // boxes written
};

// INVALID_ARGUMENT naming the option out of range (a rate outside [0, 1], a negative sigma).
Status CheckNoiseOptions(const NoiseOptions& o);

tracks::Submission NoisyDetections(const nuscenes::Dataset& ds, const NoiseOptions& o,
                                   NoiseStats* stats);

}  // namespace visa::sim

#endif  // VISA_SIM_NOISY_DETECTIONS_H_

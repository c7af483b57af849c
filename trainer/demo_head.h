// The model of the trainer demo (`visa_train_demo`, app/train_demo.h): a linear softmax head
// over the 18 occupancy values, trained by SGD on simulated per-voxel features. There is no
// camera backbone: a voxel's feature is a fixed embedding of its true label (confusable classes
// share most of their direction) plus uniform noise of the given standard deviation, seeded by
// frame and voxel, so a run is the same on every machine.
//
//   DemoHead head(grid.VoxelCount(), {.feature_dim = 16, .feature_noise = 0.9, .seed = 1});
//   DemoStep step = head.Forward(frame, labels, /*free_voxels=*/20000, epoch);
//   ... add d(VISA)/d(logit) into step.grad at head.RowOf(voxel) ...
//   head.Apply(step, /*learning_rate=*/0.5);
//   std::vector<uint8_t> pred = head.Predict(frame, labels);
//
// Not thread safe (Forward marks its voxels until Apply).
#ifndef VISA_TRAINER_DEMO_HEAD_H_
#define VISA_TRAINER_DEMO_HEAD_H_

#include <cstddef>
#include <cstdint>
#include <vector>

namespace visa::trainer {

struct DemoHeadOptions {
  int feature_dim = 16;
  double feature_noise = 0.9;  // standard deviation of the features' noise
  uint64_t seed = 1;           // of the embeddings, the features and the free-voxel sample
};

// One training step's voxels: every non-free voxel of the frame and a sample of free ones, in
// that order, with their features, logits (kNumOccupancyValues a row) and the gradient of the
// mean cross-entropy over them, to which a caller adds its own (the VISA losses') before Apply.
struct DemoStep {
  std::vector<int64_t> voxels;
  std::vector<float> features;
  std::vector<double> logits, grad;
  double occ_loss = 0;  // mean cross-entropy over the voxels
};

class DemoHead {
 public:
  // `voxel_count`: the grid's voxels (labels given to Forward and Predict have as many).
  DemoHead(int64_t voxel_count, DemoHeadOptions o);

  // The forward pass and occupancy loss of frame `frame` (its index among the demo's frames:
  // it seeds the features) over its labels; the free-voxel sample is seeded by frame and epoch.
  DemoStep Forward(size_t frame, const std::vector<uint8_t>& labels, int free_voxels, int epoch);
  // The row of `voxel` in the step last made by Forward, or -1 when it is not in it.
  int32_t RowOf(int64_t voxel) const { return slot_[voxel]; }
  // One SGD step with the step's gradient; ends the step.
  void Apply(const DemoStep& step, double learning_rate);
  // The most likely label of every voxel of frame `frame`.
  std::vector<uint8_t> Predict(size_t frame, const std::vector<uint8_t>& labels) const;

 private:
  void Logits(const float* f, double* z) const;
  void Feature(int label, uint64_t seed, float* out) const;
  uint64_t VoxelSeed(size_t frame, int64_t v) const;

  DemoHeadOptions o_;
  int d_;
  std::vector<float> emb_;     // kNumOccupancyValues x d
  std::vector<double> w_, b_;  // kNumOccupancyValues x d, kNumOccupancyValues
  std::vector<int32_t> slot_;  // voxel -> row of the current step, -1
};

}  // namespace visa::trainer

#endif  // VISA_TRAINER_DEMO_HEAD_H_

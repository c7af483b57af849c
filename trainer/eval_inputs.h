// The files `visa eval` reads, found and read as a protocol wants them: ground truth in Occ3D's
// layout (gts/<scene>/<sample token>/labels.npz, with masks: occworld, occ3d) or SurroundOcc's
// (<LIDAR_TOP file>.npy: gaussianformer, gaussianworld, surroundocc), predictions at the same
// relative path under another root (.npz with 'semantics', or .npy dense (200,200,16) or sparse
// (N,4)), and the nuScenes sample each ground-truth file belongs to.
//
//   std::vector<fs::path> gts = ListGroundTruth(gt_root, spec.protocol);   // relative, sorted
//   StatusOr<GroundTruth> g = ReadGroundTruth(gt_root / gts[0], spec, grid);
//   StatusOr<std::vector<uint8_t>> p = ReadPrediction(*FindPrediction(pred_root, gts[0]), ...);
//
// Errors: the readers' (NOT_FOUND, INVALID_ARGUMENT naming the file), and a prediction in the
// other empty-label convention (CheckEmptyLabelConvention). Thread safety: pure functions;
// a GroundTruthCache is not thread safe.
#ifndef VISA_TRAINER_EVAL_INPUTS_H_
#define VISA_TRAINER_EVAL_INPUTS_H_

#include <cstdint>
#include <deque>
#include <filesystem>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "core/status.h"
#include "nuscenes/dataset.h"
#include "trainer/grid.h"
#include "trainer/occupancy_metrics.h"

namespace visa::trainer {

// The spec of `visa eval --protocol NAME [--classes LIST] [--mask M] [--absent A]` (an empty
// text keeps the protocol's choice). INVALID_ARGUMENT naming the flag and what it accepts.
StatusOr<EvalSpec> SpecFromFlags(const std::string& protocol, const std::string& classes,
                                 const std::string& mask, const std::string& absent);

// "1,2,3" -> {1, 2, 3}: horizons in key frames (1..40; 1 = 0.5 s), sorted, duplicates removed.
// INVALID_ARGUMENT naming `flag` and the bad part.
StatusOr<std::vector<int>> ParseHorizons(const std::string& text, const std::string& flag);

// The grid of the labels a protocol reads.
const GridSpec& GridOfProtocol(Protocol p);
// "Occ3D gts/<scene>/<sample>/labels.npz" or "SurroundOcc <LIDAR_TOP file>.npy".
std::string GroundTruthLayout(Protocol p);

// Every ground-truth file under `root` (recursively), relative to it, sorted.
std::vector<std::filesystem::path> ListGroundTruth(const std::filesystem::path& root, Protocol p);

// The prediction file for a ground-truth file: the same relative path under `pred_root`, or the
// same with the other extension (.npz <-> .npy); nullopt when neither exists.
std::optional<std::filesystem::path> FindPrediction(const std::filesystem::path& pred_root,
                                                    const std::filesystem::path& rel);

// A prediction in the spec's convention (sparse files' absent voxels empty: 0 under
// zero_is_empty, else 17), refused when written in the other one.
StatusOr<std::vector<uint8_t>> ReadPrediction(const std::filesystem::path& path,
                                              const GridSpec& grid, const EvalSpec& spec);

// One ground-truth frame: the labels and the mask the spec asks for (empty when none).
struct GroundTruth {
  std::vector<uint8_t> labels, mask;
};
StatusOr<GroundTruth> ReadGroundTruth(const std::filesystem::path& path, const EvalSpec& spec,
                                      const GridSpec& grid);

// The last few ground-truth frames read, so that a pass in time order reads each label file
// once (frame t reads t+1..t+K, which frame t+1 then finds here). Owns the frames; a pointer
// returned stays valid until `capacity` further frames were read.
class GroundTruthCache {
 public:
  explicit GroundTruthCache(size_t capacity) : capacity_(capacity) {}
  StatusOr<const GroundTruth*> Get(const std::filesystem::path& path, const EvalSpec& spec,
                                   const GridSpec& grid);

 private:
  size_t capacity_;
  std::deque<std::pair<std::filesystem::path, std::unique_ptr<GroundTruth>>> entries_;
};

// The dataset sample of each ground-truth file: Occ3D names the sample token as the file's
// directory; SurroundOcc names the LIDAR_TOP file (<basename>.npy). Files naming no sample
// are left out.
std::map<std::filesystem::path, int> SamplesOfGroundTruth(
    const nuscenes::Dataset& ds, const std::vector<std::filesystem::path>& gts, bool occ3d);

}  // namespace visa::trainer

#endif  // VISA_TRAINER_EVAL_INPUTS_H_

// Occupancy metrics as each reference codebase computes them (docs/evaluation.md): confusion
// matrices summed over every evaluated voxel of a split, then per-class IoU = TP / (TP + FP +
// FN), mIoU, geometry IoU, object mIoU (classes 1..10), rare mIoU (bicycle, bus,
// construction_vehicle, motorcycle, traffic_cone, trailer), and the same within 20 m of the ego
// (near field: horizontal distance sqrt(x^2 + y^2) of the voxel center <= 20 m, in the grid
// frame, whose origin is the ego / LIDAR_TOP).
// A protocol is named after the code whose numbers it reproduces; each fixes the conventions of
// an EvalSpec (flags may override the mask, the classes and the absent-class rule):
//   occworld        OccWorld's MeanIoU (utils/metric_util.py): every voxel scored, mIoU over
//                   0..16, a class absent from the ground truth counts 100; geometry != 17.
//   occ3d           the Occ3D challenge's Metric_mIoU: only voxels with mask_camera, mIoU over
//                   0..16, a class with TP + FP + FN = 0 is left out (nanmean).
//   gaussianformer  GaussianFormer's MeanIoU (misc/metric_util.py) on SurroundOcc labels:
//                   ground-truth noise (0) not scored, mIoU over 1..16, absent counts 100.
//   gaussianworld   GaussianWorld's IOUEvalBatch(n_classes=18, ignore=[0]) (utils/iou_eval.py,
//                   eval.py): row and column of label 0 zeroed (gt noise and a predicted 0 drop
//                   out of the class IoUs), IoU = TP / (union + 1e-15) (absent: 0), mIoU over
//                   1..16; geometry (x > 0) & (x < 17) on both sides over every voxel.
//   surroundocc     SurroundOcc's evaluation_semantic (datasets/evaluation_metrics.py): 0 is
//                   empty in labels and predictions (gt noise merged into empty), geometry
//                   gt != 0 vs pred != 0, mIoU np.mean over 1..16: a class absent from ground
//                   truth and prediction is 0/0 = NaN and so is the mIoU.
//
//   OccupancyEvaluator e(SpecFor(Protocol::kGaussianFormer), SurroundOccGrid());
//   e.Add(gt, pred);                    // per frame; a camera or lidar mask passes `mask`
//   OccupancyMetrics m = e.Result();    // m.miou, m.class_iou[4] (car), m.near.object_miou ...
//
// Thread safety: an evaluator is not thread safe; merge per-thread evaluators with Merge().
#ifndef VISA_TRAINER_OCCUPANCY_METRICS_H_
#define VISA_TRAINER_OCCUPANCY_METRICS_H_

#include <array>
#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "core/status.h"
#include "core/taxonomy.h"
#include "trainer/grid.h"

namespace visa::trainer {

enum class Protocol : uint8_t {
  kGaussianFormer = 0,
  kOcc3d,
  kOccWorld,
  kGaussianWorld,
  kSurroundOcc
};
// "gaussianformer", "occ3d", "occworld", "gaussianworld", "surroundocc".
std::string_view ProtocolName(Protocol p);
std::optional<Protocol> ProtocolFromName(std::string_view name);
// "occworld, occ3d, gaussianformer, gaussianworld or surroundocc": for usage messages.
std::string ProtocolNames();
// Occ3D labels (gts/<scene>/<sample>/labels.npz, with masks: occworld, occ3d) or SurroundOcc
// ones (<LIDAR_TOP file>.npy, no masks: the other three).
bool ReadsOcc3dLabels(Protocol p);

// Which voxels are scored: all, or those whose mask_camera / mask_lidar is set.
enum class EvalMask : uint8_t { kNone = 0, kCamera, kLidar };
std::string_view EvalMaskName(EvalMask m);  // "none", "camera", "lidar"
std::optional<EvalMask> EvalMaskFromName(std::string_view name);

// The IoU of a class with TP + FP + FN = 0 (absent from ground truth and prediction), and of a
// class absent from the ground truth only:
//   skip  no IoU (NaN), left out of the means (the Occ3D challenge's nanmean); predicted but
//         absent from the ground truth scores 0.
//   full  100 whenever the class is absent from the ground truth, whatever was predicted
//         (OccWorld's and GaussianFormer's `total_seen == 0 -> 1`).
//   zero  TP / (TP + FP + FN + 1e-15): 0 (GaussianWorld's iou_eval.py), and in the means.
//   nan   TP / union = 0/0 = NaN, and a mean over it is NaN too (SurroundOcc's np.mean).
enum class AbsentClass : uint8_t { kSkip = 0, kFull, kZero, kNan };
std::string_view AbsentClassName(AbsentClass a);  // "skip", "full", "zero", "nan"
std::optional<AbsentClass> AbsentClassFromName(std::string_view name);

// The geometry (occupied vs empty) IoU: occupied = not free (!= 17) on both sides, over the
// scored voxels; or occupied = a class 1..16 on both sides, so that noise and a predicted 0 are
// empty (GaussianWorld's `(label > 0) & (label < 17)`).
enum class Geometry : uint8_t { kNotFree = 0, kClasses1To16 };
std::string_view GeometryName(Geometry g);  // "not_free", "classes_1_16"

// Everything a protocol fixes. SpecFor() gives a protocol's; flags may then override fields.
struct EvalSpec {
  Protocol protocol = Protocol::kGaussianFormer;  // the base (and the label format it reads)
  EvalMask mask = EvalMask::kNone;
  bool ignore_gt_noise = false;  // ground-truth 0 not scored at all (GaussianFormer's gt != 0)
  // The row and column of label 0 zeroed in the class IoUs only (GaussianWorld's ignore=[0]):
  // a voxel whose ground truth or prediction is 0 is no TP, FP or FN of any class.
  bool ignore_label0 = false;
  // 0 is empty in labels and predictions (SurroundOcc): 0 is read as free (17) on both sides,
  // which merges ground-truth noise into empty.
  bool zero_is_empty = false;
  Geometry geometry = Geometry::kNotFree;
  std::vector<int> miou_classes;  // ascending, in 0..16
  AbsentClass absent = AbsentClass::kSkip;

  // "classes 1-16 (16), mask camera, every label scored, ...": the table's header.
  std::string Describe() const;
};
EvalSpec SpecFor(Protocol p);

// The comma-separated parts of `text`, spaces trimmed ("" is one empty part).
std::vector<std::string_view> CommaParts(std::string_view text);

// Parses a class list: comma-separated values and ranges of occupancy labels 0..16 ("1-16",
// "0,2-4,8"); sorted, duplicates removed. INVALID_ARGUMENT naming the bad part.
StatusOr<std::vector<int>> ParseClassList(std::string_view text);

// counts[gt][pred] over the 18 occupancy values.
struct ConfusionMatrix {
  std::array<std::array<int64_t, kNumOccupancyValues>, kNumOccupancyValues> counts{};
  void Add(int gt, int pred) { ++counts[gt][pred]; }
  void Merge(const ConfusionMatrix& o);
  int64_t Total() const;
};

struct MetricSet {
  double iou = 0;   // geometry (occupied vs empty, as the spec's Geometry says), percent
  double miou = 0;  // percent
  double object_miou = 0;
  double rare_miou = 0;
  std::array<double, kNumOccupancyValues> class_iou{};  // percent, NaN when undefined
  int64_t voxels = 0;                                   // evaluated
};

struct OccupancyMetrics {
  EvalSpec spec;
  int64_t frames = 0;
  MetricSet all;
  MetricSet near;  // within 20 m
};

// The metrics of one confusion matrix under a spec (its classes and absent-class rule).
MetricSet MetricsFromConfusion(const ConfusionMatrix& m, const EvalSpec& spec);
// The classes whose IoUs make up a protocol's mIoU (1..16, or 0..16 for occworld and occ3d).
std::vector<int> MiouClasses(Protocol p);

// Refuses a prediction written in the other empty-label convention, before it is scored:
// under surroundocc (0 = empty) a prediction holding 17 (the free label of the other codebases);
// under the others one with no 17 at all and at least half of its voxels 0 (SurroundOcc's own
// files), which they would score as almost entirely occupied. INVALID_ARGUMENT naming `what`
// and the protocol to use.
Status CheckEmptyLabelConvention(std::span<const uint8_t> pred, const EvalSpec& spec,
                                 const std::string& what);

class OccupancyEvaluator {
 public:
  OccupancyEvaluator(EvalSpec spec, const GridSpec& grid, double near_radius_m = 20.0);
  OccupancyEvaluator(Protocol protocol, const GridSpec& grid, double near_radius_m = 20.0)
      : OccupancyEvaluator(SpecFor(protocol), grid, near_radius_m) {}

  // One frame: dense gt and pred of grid.VoxelCount() labels; `mask` (mask_camera or
  // mask_lidar, as the spec says) is required when the spec has a mask and ignored otherwise.
  // Labels in the spec's convention (with zero_is_empty, 0 and 17 both mean empty).
  // `scored`, when given, leaves out the voxels where it is 0 as well (a rollout's voxels
  // without a source). INVALID_ARGUMENT on sizes or labels > 17.
  Status Add(std::span<const uint8_t> gt, std::span<const uint8_t> pred,
             std::span<const uint8_t> mask = {}, std::span<const uint8_t> scored = {});
  void Merge(const OccupancyEvaluator& other);
  OccupancyMetrics Result() const;

  const ConfusionMatrix& confusion() const { return all_; }
  const ConfusionMatrix& near_confusion() const { return near_; }

 private:
  EvalSpec spec_;
  const GridSpec& grid_;
  std::vector<uint8_t> is_near_;  // per voxel
  ConfusionMatrix all_, near_;
  int64_t frames_ = 0;
};

// The paper's table layout: a header row of IoU, mIoU and the per-class IoUs, one row of
// figures, then object / rare mIoU and the near-field line.
std::string FormatMetricsTable(const OccupancyMetrics& m, std::string_view method);

}  // namespace visa::trainer

#endif  // VISA_TRAINER_OCCUPANCY_METRICS_H_

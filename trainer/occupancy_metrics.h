// Occupancy metrics as each reference codebase computes them (docs/evaluation.md): confusion
// matrices summed over every evaluated voxel of a split, then per-class IoU = TP / (TP + FP +
// FN), mIoU, geometry IoU (occupied = any value but 17, free), object mIoU (classes 1..10), rare
// mIoU (bicycle, bus, construction_vehicle, motorcycle, traffic_cone, trailer), and the same
// within 20 m of the ego (near field: horizontal distance sqrt(x^2 + y^2) of the voxel center
// <= 20 m, in the grid frame, whose origin is the ego / LIDAR_TOP).
// A protocol is named after the code whose numbers it reproduces; each fixes four conventions
// (an EvalSpec, which flags may override):
//   occworld     OccWorld's MeanIoU: every voxel scored (no mask), mIoU over 0..16, a class
//                absent from the ground truth counts as IoU 100 (its `ious.append(1)`).
//   occ3d        the Occ3D challenge's Metric_mIoU: only voxels with mask_camera, mIoU over
//                0..16, a class with TP + FP + FN = 0 has no IoU and is left out (nanmean).
//   surroundocc  GaussianFormer / GaussianWorld (SurroundOcc labels): ground-truth noise (0)
//                not scored, mIoU over 1..16, a class absent from the ground truth counts 100.
//
//   OccupancyEvaluator e(SpecFor(Protocol::kSurroundOcc), SurroundOccGrid());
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

enum class Protocol : uint8_t { kSurroundOcc = 0, kOcc3d, kOccWorld };
std::string_view ProtocolName(Protocol p);  // "surroundocc", "occ3d", "occworld"
std::optional<Protocol> ProtocolFromName(std::string_view name);

// Which voxels are scored: all, or those whose mask_camera / mask_lidar is set.
enum class EvalMask : uint8_t { kNone = 0, kCamera, kLidar };
std::string_view EvalMaskName(EvalMask m);  // "none", "camera", "lidar"
std::optional<EvalMask> EvalMaskFromName(std::string_view name);

// How a class that never occurs in the ground truth enters the means: left out (NaN, the
// Occ3D challenge's nanmean; a class predicted but absent then scores 0) or counted as 100
// (OccWorld's and GaussianFormer's MeanIoU, whatever was predicted).
enum class AbsentClass : uint8_t { kSkip = 0, kFull };
std::string_view AbsentClassName(AbsentClass a);  // "skip", "full"
std::optional<AbsentClass> AbsentClassFromName(std::string_view name);

// Everything a protocol fixes. SpecFor() gives a protocol's; flags may then override fields.
struct EvalSpec {
  Protocol protocol = Protocol::kSurroundOcc;  // the base (and the label format it reads)
  EvalMask mask = EvalMask::kNone;
  bool ignore_gt_noise = false;   // ground-truth 0 not scored
  std::vector<int> miou_classes;  // ascending, in 0..16
  AbsentClass absent = AbsentClass::kSkip;

  // "classes 1-16, mask camera, noise scored, absent classes skipped": the table's header.
  std::string Describe() const;
};
EvalSpec SpecFor(Protocol p);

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
  double iou = 0;   // geometry (occupied vs empty), percent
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
// The classes whose IoUs make up a protocol's mIoU (1..16, or 0..16).
std::vector<int> MiouClasses(Protocol p);

class OccupancyEvaluator {
 public:
  OccupancyEvaluator(EvalSpec spec, const GridSpec& grid, double near_radius_m = 20.0);
  OccupancyEvaluator(Protocol protocol, const GridSpec& grid, double near_radius_m = 20.0)
      : OccupancyEvaluator(SpecFor(protocol), grid, near_radius_m) {}

  // One frame: dense gt and pred of grid.VoxelCount() labels; `mask` (mask_camera or
  // mask_lidar, as the spec says) is required when the spec has a mask and ignored otherwise.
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

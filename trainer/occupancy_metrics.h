// Occupancy metrics as the reference code computes them (reference doc, "Metrics"): confusion
// matrices summed over every evaluated voxel of a split, then per-class IoU = TP / (TP + FP +
// FN), mIoU, geometry IoU, object mIoU (classes 1..10), rare mIoU (bicycle, bus,
// construction_vehicle, motorcycle, traffic_cone, trailer), and the same within 20 m of the ego
// (near field: horizontal distance sqrt(x^2 + y^2) of the voxel center <= 20 m, in the grid
// frame, whose origin is the ego / LIDAR_TOP).
//   SurroundOcc protocol: voxels whose ground truth is 0 (noise) are ignored; geometry treats
//     1..16 as occupied and 17 as empty (a predicted 0 counts as occupied); mIoU over 1..16.
//   Occ3D protocol: only voxels with mask_camera set; mIoU over 0..16 (free excluded);
//     geometry treats 0..16 as occupied.
// A class that never occurs in the ground truth nor the prediction has no IoU (NaN) and is left
// out of the means.
//
//   OccupancyEvaluator e(Protocol::kSurroundOcc, SurroundOccGrid());
//   e.Add(gt, pred);                    // per frame; Occ3D also passes mask_camera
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

enum class Protocol : uint8_t { kSurroundOcc = 0, kOcc3d };
std::string_view ProtocolName(Protocol p);  // "surroundocc", "occ3d"
std::optional<Protocol> ProtocolFromName(std::string_view name);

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
  Protocol protocol = Protocol::kSurroundOcc;
  int64_t frames = 0;
  MetricSet all;
  MetricSet near;  // within 20 m
};

// The metrics of one confusion matrix under a protocol.
MetricSet MetricsFromConfusion(const ConfusionMatrix& m, Protocol p);
// The classes whose IoUs make up the protocol's mIoU (1..16, or 0..16).
std::vector<int> MiouClasses(Protocol p);

class OccupancyEvaluator {
 public:
  OccupancyEvaluator(Protocol protocol, const GridSpec& grid, double near_radius_m = 20.0);

  // One frame: dense gt and pred of grid.VoxelCount() labels; `mask` (mask_camera) is required
  // under Occ3D and ignored under SurroundOcc. INVALID_ARGUMENT on sizes or labels > 17.
  Status Add(std::span<const uint8_t> gt, std::span<const uint8_t> pred,
             std::span<const uint8_t> mask = {});
  void Merge(const OccupancyEvaluator& other);
  OccupancyMetrics Result() const;

  const ConfusionMatrix& confusion() const { return all_; }
  const ConfusionMatrix& near_confusion() const { return near_; }

 private:
  Protocol protocol_;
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

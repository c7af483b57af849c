// Why a frame's box was not used by a VISA loss: one reason per loss (L_tax, L_attr, L_graph),
// in every per-box report (FrameBoxReport, `visa loss` output, Python's last_reports), so that
// a loss of exactly 0 always says why. The string names are stable (scripts match them).
//
//   LossReasons why = report.why;
//   if (why[kTaxLoss] != SkipReason::kUsed) log << SkipReasonName(why[kTaxLoss]);  //
//   "q_below_tau_q"
//
// The reasons are checked in the order of the pipeline, and a box gets the first that applies:
// the loss switched off; the audit (none, its status, another frame); the filters of that loss;
// grounding (outside the grid, no voxel of its class, fewer than min_voxels); the box caps.
//
// Thread safety: pure functions over constants.
#ifndef VISA_TRAINER_SKIP_REASON_H_
#define VISA_TRAINER_SKIP_REASON_H_

#include <array>
#include <cstdint>
#include <optional>
#include <string_view>

namespace visa::trainer {

enum class SkipReason : uint8_t {
  kUsed = 0,         // "used": the loss used the box
  kLossOff,          // "loss_off": use_tax / use_attr / use_graph is false
  kNoAudit,          // "no_audit": no record under the box's audit key (or the prior gave none)
  kAuditStatus,      // "audit_status": the record is invalid (only valid/repaired are used)
  kOtherFrame,       // "other_frame": track_broadcast off and the crop is from another frame
  kNoClass,          // "no_class": the audit has no usable class or class confidence (L_tax)
  kNoReliability,    // "no_reliability": the audit has no usable visual reliability r
  kLowConfidence,    // "q_below_tau_q": class confidence q < tau_q (L_tax)
  kLowReliability,   // "r_below_tau_r": reliability r < tau_r
  kNoAttributes,     // "no_attributes": the audit has no usable attribute vector
  kEmptyAttributes,  // "empty_attributes": no attribute is true (a graph node needs one)
  kOutsideGrid,      // "outside_grid": the enlarged box holds no voxel centre of the grid
  kNoClassVoxels,    // "no_class_voxels": no voxel inside the box has the box's class
  kFewVoxels,        // "few_voxels": fewer matched voxels (or rows given) than min_voxels
  kCapped,           // "capped": cut by max_instance_boxes or max_graph_boxes
};
inline constexpr int kNumSkipReasons = 15;

inline constexpr int kTaxLoss = 0, kAttrLoss = 1, kGraphLoss = 2;
// One reason per loss: [kTaxLoss], [kAttrLoss], [kGraphLoss].
using LossReasons = std::array<SkipReason, 3>;
inline constexpr std::array<std::string_view, 3> kLossNames = {"tax", "attr", "graph"};

std::string_view SkipReasonName(SkipReason r);
// A short explanation for messages ("fewer matched voxels than min_voxels").
std::string_view SkipReasonText(SkipReason r);
std::optional<SkipReason> SkipReasonFromName(std::string_view name);

// The reason of a box no loss used: the first of tax, attr, graph that is not loss_off (kUsed
// when some loss used it; loss_off when every loss is off).
SkipReason PrimaryReason(const LossReasons& why);

}  // namespace visa::trainer

#endif  // VISA_TRAINER_SKIP_REASON_H_

#include "trainer/skip_reason.h"

namespace visa::trainer {
namespace {

struct ReasonInfo {
  std::string_view name, text;
};
constexpr std::array<ReasonInfo, kNumSkipReasons> kReasons = {{
    {"used", "used"},
    {"loss_off", "the loss is switched off (use_tax / use_attr / use_graph)"},
    {"no_audit", "no audit under the box's audit key"},
    {"audit_status", "the audit is invalid (only valid or repaired audits are used)"},
    {"other_frame", "the audit's crop is from another frame and track_broadcast is off"},
    {"no_class", "the audit gives no usable class or class confidence"},
    {"no_reliability", "the audit gives no usable visual reliability"},
    {"q_below_tau_q", "class confidence q below tau_q"},
    {"r_below_tau_r", "visual reliability r below tau_r"},
    {"no_attributes", "the audit gives no usable attribute vector"},
    {"empty_attributes", "no attribute is true (a graph node needs one)"},
    {"outside_grid", "the box lies outside the grid"},
    {"no_class_voxels", "no voxel of the box's class inside the box"},
    {"few_voxels", "fewer matched voxels than min_voxels"},
    {"capped", "cut by the box cap (max_instance_boxes / max_graph_boxes)"},
}};

}  // namespace

std::string_view SkipReasonName(SkipReason r) { return kReasons[static_cast<int>(r)].name; }

std::string_view SkipReasonText(SkipReason r) { return kReasons[static_cast<int>(r)].text; }

std::optional<SkipReason> SkipReasonFromName(std::string_view name) {
  for (int i = 0; i < kNumSkipReasons; ++i) {
    if (kReasons[i].name == name) return static_cast<SkipReason>(i);
  }
  return std::nullopt;
}

SkipReason PrimaryReason(const LossReasons& why) {
  for (SkipReason r : why) {
    if (r == SkipReason::kUsed) return r;
  }
  for (SkipReason r : why) {
    if (r != SkipReason::kLossOff) return r;
  }
  return SkipReason::kLossOff;
}

}  // namespace visa::trainer

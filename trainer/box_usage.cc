#include "trainer/box_usage.h"

#include <algorithm>
#include <cstdio>

namespace visa::trainer {
namespace {

std::string Percent(int64_t part, int64_t whole) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.0f%%", whole > 0 ? 100.0 * part / whole : 0.0);
  return buf;
}

std::string GridText(const GridSpec& g) {
  char buf[160];
  std::snprintf(buf, sizeof buf, "[%g, %g, %g] to [%g, %g, %g] m, %s frame", g.min.x(), g.min.y(),
                g.min.z(), g.min.x() + g.dims.x() * g.voxel_size.x(),
                g.min.y() + g.dims.y() * g.voxel_size.y(),
                g.min.z() + g.dims.z() * g.voxel_size.z(),
                g.frame == OccupancyFrame::kEgo ? "ego" : "LIDAR_TOP");
  return buf;
}

// What to check for the most common reason.
std::string Hint(SkipReason r, std::string_view grid) {
  const std::string in_grid = grid.empty() ? "" : " of the " + std::string(grid) + " grid";
  switch (r) {
    case SkipReason::kNoAudit:
      return "are these boxes' audit keys (instance tokens) in the audit source?";
    case SkipReason::kAuditStatus:
      return "the source's audits for these boxes are invalid";
    case SkipReason::kOutsideGrid:
    case SkipReason::kNoClassVoxels:
      return "are the boxes and the labels in the frame" + in_grid +
             ", and is it the grid of "
             "the labels?";
    case SkipReason::kFewVoxels:
      return "check min_voxels, the box sizes and the labels";
    case SkipReason::kLowConfidence:
    case SkipReason::kLowReliability:
      return "check tau_q / tau_r, or the audits' numbers";
    default:
      return "";
  }
}

}  // namespace

void BoxUsage::AddBox(const LossReasons& why, bool outside) {
  ++boxes;
  outside_grid += outside;
  SkipReason r = PrimaryReason(why);
  if (r == SkipReason::kUsed) {
    ++used;
  } else {
    ++unused[static_cast<int>(r)];
  }
}

void BoxUsage::Merge(const BoxUsage& o) {
  boxes += o.boxes;
  used += o.used;
  outside_grid += o.outside_grid;
  for (int i = 0; i < kNumSkipReasons; ++i) unused[i] += o.unused[i];
}

SkipReason BoxUsage::MostCommon() const {
  int best = 0;
  for (int i = 1; i < kNumSkipReasons; ++i) {
    if (unused[i] > unused[best]) best = i;
  }
  return unused[best] > 0 ? static_cast<SkipReason>(best) : SkipReason::kUsed;
}

std::string BoxUsage::ZeroLossWarning(std::string_view grid_name) const {
  if (boxes == 0 || used > 0) return "";
  SkipReason r = MostCommon();
  std::string hint = Hint(r, grid_name);
  return "no VISA loss used any of the " + std::to_string(boxes) +
         " boxes given (the losses are 0); most common reason: " + std::string(SkipReasonName(r)) +
         " (" + std::string(SkipReasonText(r)) + ") for " +
         std::to_string(unused[static_cast<int>(r)]) + " of " + std::to_string(boxes) + " boxes" +
         (hint.empty() ? "" : "; " + hint);
}

std::string BoxUsage::OutsideGridWarning(const GridSpec& grid, double max_share) const {
  if (boxes == 0 || outside_grid <= max_share * boxes) return "";
  return Percent(outside_grid, boxes) + " of the " + std::to_string(boxes) +
         " boxes given lie outside the " + std::string(grid.name) + " grid (" + GridText(grid) +
         "): are the boxes in that grid's frame, and is it the grid of the labels?";
}

UsageMonitor::UsageMonitor(const GridSpec& grid, int every_calls, double low_share)
    : grid_(grid), every_(std::max(every_calls, 1)), low_share_(low_share) {}

std::vector<std::string> UsageMonitor::Observe(const BoxUsage& call) {
  std::vector<std::string> out;
  std::string zero = call.ZeroLossWarning(grid_.name);
  if (!zero.empty()) out.push_back(zero);
  std::string outside = call.OutsideGridWarning(grid_);
  if (!outside.empty()) out.push_back(outside);
  window_.Merge(call);
  if (++calls_ < every_) return out;
  // A call that used no box has warned already.
  if (window_.used > 0 && window_.used < low_share_ * window_.boxes) {
    SkipReason r = window_.MostCommon();
    out.push_back("over the last " + std::to_string(calls_) + " calls the VISA losses used " +
                  std::to_string(window_.used) + " of " + std::to_string(window_.boxes) +
                  " boxes (" + Percent(window_.used, window_.boxes) + ", below " +
                  Percent(static_cast<int64_t>(low_share_ * 1000), 1000) +
                  "); most common reason: " + std::string(SkipReasonName(r)) + " (" +
                  std::string(SkipReasonText(r)) + ")");
  }
  calls_ = 0;
  window_ = BoxUsage();
  return out;
}

}  // namespace visa::trainer

#include "storage/reaudit.h"

#include <cmath>

#include "core/checked_number.h"
#include "core/view_key.h"
#include "storage/bank.h"

namespace visa::storage {

Status ValidateReauditPolicy(const ReauditPolicy& p, const std::string& below_name,
                             const std::string& views_name) {
  if (!p.enabled) {
    if (p.max_views == kMaxViews) return Status::Ok();
    return Status::InvalidArgument(views_name + ": needs " + below_name +
                                   "; the re-audit policy is off without it");
  }
  if (!(p.below_reliability >= 0 && p.below_reliability <= 1)) {
    return Status::InvalidArgument(below_name + ": must be a reliability in [0, 1], got " +
                                   ShortNumber(p.below_reliability) +
                                   " (audits below it are re-audited from the next view)");
  }
  if (p.max_views < 1 || p.max_views > kMaxViews) {
    return Status::InvalidArgument(views_name + ": must be in [1, " + std::to_string(kMaxViews) +
                                   "], got " + std::to_string(p.max_views) +
                                   " (views per instance that may be audited, view 0 included)");
  }
  return Status::Ok();
}

bool UsableForPolicy(std::optional<AuditStatus> status, std::optional<double> reliability,
                     double below_reliability) {
  if (!status || (*status != AuditStatus::kValid && *status != AuditStatus::kRepaired)) {
    return false;
  }
  return reliability && *reliability >= below_reliability;
}

std::optional<size_t> ChooseView(const std::vector<ViewRow>& rows) {
  std::optional<size_t> best;
  auto rel = [&](size_t i) { return rows[i].reliability.value_or(-1.0); };
  for (size_t i = 0; i < rows.size(); ++i) {
    const ViewRow& r = rows[i];
    if (!r.status || (*r.status != AuditStatus::kValid && *r.status != AuditStatus::kRepaired)) {
      continue;
    }
    if (!best || rel(i) > rel(*best) || (rel(i) == rel(*best) && r.rank < rows[*best].rank)) {
      best = i;
    }
  }
  if (best) return best;
  for (size_t i = 0; i < rows.size(); ++i) {
    if (rows[i].status && (!best || rows[i].rank < rows[*best].rank)) best = i;
  }
  return best;
}

namespace {

bool InFlight(const ViewRow& r) {
  return r.state == static_cast<int>(CropState::kPending) ||
         r.state == static_cast<int>(CropState::kLeased);
}

bool AnyUsable(const std::vector<ViewRow>& rows, const ReauditPolicy& p) {
  for (const ViewRow& r : rows) {
    if (r.status && UsableForPolicy(r.status, r.reliability, p.below_reliability)) return true;
  }
  return false;
}

}  // namespace

std::optional<size_t> ViewToRelease(const std::vector<ViewRow>& rows, const ReauditPolicy& p) {
  if (!p.enabled) return std::nullopt;
  bool audited = false;
  std::optional<size_t> next;
  for (size_t i = 0; i < rows.size(); ++i) {
    const ViewRow& r = rows[i];
    if (InFlight(r)) return std::nullopt;  // one view at a time
    if (r.status) audited = true;
    if (r.state == static_cast<int>(CropState::kHeld) && r.rank >= 1 &&
        (!next || r.rank < rows[*next].rank)) {
      next = i;
    }
  }
  if (!audited || !next || rows[*next].rank >= p.max_views || AnyUsable(rows, p)) {
    return std::nullopt;
  }
  return next;
}

std::vector<size_t> ViewsToHold(const std::vector<ViewRow>& rows, const ReauditPolicy& p) {
  std::vector<size_t> out;
  const bool usable = p.enabled && AnyUsable(rows, p);
  for (size_t i = 0; i < rows.size(); ++i) {
    const ViewRow& r = rows[i];
    if (r.rank < 1 || r.state != static_cast<int>(CropState::kPending)) continue;
    if (!p.enabled || usable || r.rank >= p.max_views) out.push_back(i);
  }
  return out;
}

}  // namespace visa::storage

// The re-audit policy and the chosen audit of an instance, as pure functions over the rows of
// one instance's views (the bank applies them inside its write transactions, bank_views.cc).
//
// An instance is a track: view 0 is its first crop (audit key = the instance key), views k >= 1
// its next-best crops (audit key "<instance>#v<k>", core/view_key.h). Views k >= 1 are stored
// held (CropState::kHeld): never leased until the policy releases one.
//
// The policy (off by default): when every audited view of an instance is unusable (status
// invalid or failed, or reliability below `below_reliability`), no view of it is pending or
// leased, and its lowest-ranked held view k has k < max_views, view k is released (made
// pending). So views are audited one at a time, best-ranked first, until one is usable or the
// views (or max_views) run out.
//
// The chosen audit: the most reliable valid (valid or repaired) audit among the audited views;
// ties go to the lower view rank; an absent reliability ranks below every value. When no view
// is valid: view 0's record when it is audited, else the lowest-ranked audited view.
//
// Thread safety: plain values and pure functions.
#ifndef VISA_STORAGE_REAUDIT_H_
#define VISA_STORAGE_REAUDIT_H_

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "core/records.h"
#include "core/status.h"
#include "core/view_key.h"

namespace visa::storage {

// The one shape of the policy: `visa serve`'s and `visa audit`'s configuration hold it
// (config/serve_config.h: giving reaudit.below_reliability turns it on).
struct ReauditPolicy {
  bool enabled = false;
  double below_reliability = 0;   // in [0, 1]: a valid audit below it is not usable
  int64_t max_views = kMaxViews;  // views 0 .. max_views - 1 may be audited; in [1, kMaxViews]

  friend bool operator==(const ReauditPolicy&, const ReauditPolicy&) = default;
};

// The one check of a policy. INVALID_ARGUMENT naming `below_name` / `views_name` (the caller's
// TOML key or flag) and the value for a reliability outside [0, 1] (or not a number) or a view
// count outside [1, kMaxViews]; and for a view count other than every view on a policy that
// is off ("needs" the reliability: the count alone would change nothing).
Status ValidateReauditPolicy(const ReauditPolicy& p, const std::string& below_name,
                             const std::string& views_name);

// One view of an instance as stored (only what the policy and the choice read).
struct ViewRow {
  int64_t id = 0;                     // items.id
  int rank = 0;                       // view_rank
  int state = 0;                      // CropState value
  std::optional<AuditStatus> status;  // nullopt = not audited
  std::optional<double> reliability;
  bool chosen = false;  // recorded as the instance's chosen audit
};

// Whether an audit counts as usable for the policy: valid or repaired with reliability >= R.
bool UsableForPolicy(std::optional<AuditStatus> status, std::optional<double> reliability,
                     double below_reliability);

// Index in `rows` of the chosen audit (see above); nullopt when no view is audited.
std::optional<size_t> ChooseView(const std::vector<ViewRow>& rows);

// Index in `rows` of the held view the policy releases now; nullopt when none.
std::optional<size_t> ViewToRelease(const std::vector<ViewRow>& rows, const ReauditPolicy& p);

// Indexes in `rows` of pending views k >= 1 the policy would not have released (policy off,
// an audited view is usable, or k >= max_views): reconciliation holds them again.
std::vector<size_t> ViewsToHold(const std::vector<ViewRow>& rows, const ReauditPolicy& p);

}  // namespace visa::storage

#endif  // VISA_STORAGE_REAUDIT_H_

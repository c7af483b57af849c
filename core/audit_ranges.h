// The documented ranges of a canonical audit (docs/audit_model.md), as one check: what the
// canonicalizer's output always holds (its fuzzer traps on a violation of this check) and
// what every writer of the bank and the trainer's losses refuse otherwise.
//
//   Status s = CheckAuditRanges(record.audit, "audit");
//   // "audit.visual_reliability: 1e+308 is outside [0, 1]"
//
// Ranges: class_confidence, motion_likelihood, visual_reliability and each confusion's
// confidence finite and in [0, 1]; at most 3 possible_confusions, of distinct classes (the
// audited class may be one); subtype and reason valid UTF-8. Errors: INVALID_ARGUMENT naming
// `where` (when not empty) and the field. Thread safety: a pure function.
#ifndef VISA_CORE_AUDIT_RANGES_H_
#define VISA_CORE_AUDIT_RANGES_H_

#include <string_view>

#include "core/records.h"
#include "core/status.h"

namespace visa {

inline constexpr size_t kMaxCanonicalConfusions = 3;

Status CheckAuditRanges(const CanonicalAudit& a, std::string_view where);

}  // namespace visa

#endif  // VISA_CORE_AUDIT_RANGES_H_

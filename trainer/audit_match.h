// Matching a frame's boxes to their audits (Appendix "Voxel grounding and filtering"): by the
// nuScenes instance token when the box has one, else by scene, frame index and box index
// (core/records.h FallbackAuditKey). Track broadcast: an instance's audit, made from one crop,
// applies to every frame of its track; without it (the Table 4 ablation) it applies only in
// the frame its crop came from.
//
//   std::string key = AuditKeyOf(frame, box);
//   const AuditRecord* a = MatchAudit(frame, box, lookup, options);   // nullptr: no audit
//
// Only audits with status valid or repaired are used. Thread safety: pure functions; the
// lookup must be safe to call from the calling thread.
#ifndef VISA_TRAINER_AUDIT_MATCH_H_
#define VISA_TRAINER_AUDIT_MATCH_H_

#include <functional>
#include <string>

#include "core/records.h"
#include "trainer/frame.h"
#include "trainer/skip_reason.h"
#include "trainer/visa_options.h"

namespace visa::trainer {

// The record stored under `key`, or nullptr. The pointer must stay valid for the call that
// received it.
using AuditLookup = std::function<const AuditRecord*(const std::string& key)>;

std::string AuditKeyOf(const Frame& frame, const FrameBox& box);

// Whether the audit's crop was taken in `frame` (same sample token when both have one, else
// same scene and frame index).
bool AuditFromFrame(const AuditRecord& record, const Frame& frame);

// `why` (optional) receives kNoAudit, kAuditStatus or kOtherFrame when nullptr is returned,
// else kUsed.
const AuditRecord* MatchAudit(const Frame& frame, const FrameBox& box, const AuditLookup& lookup,
                              const VisaOptions& options, SkipReason* why = nullptr);

}  // namespace visa::trainer

#endif  // VISA_TRAINER_AUDIT_MATCH_H_

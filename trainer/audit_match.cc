#include "trainer/audit_match.h"

namespace visa::trainer {

std::string AuditKeyOf(const Frame& frame, const FrameBox& box) {
  if (!box.instance_token.empty()) return box.instance_token;
  return FallbackAuditKey(frame.scene_token, frame.frame_index, box.box_index);
}

bool AuditFromFrame(const AuditRecord& record, const Frame& frame) {
  const CropRecord& c = record.crop;
  if (!c.sample_token.empty() && !frame.sample_token.empty()) {
    return c.sample_token == frame.sample_token;
  }
  return c.scene_token == frame.scene_token && c.frame_index == frame.frame_index;
}

const AuditRecord* MatchAudit(const Frame& frame, const FrameBox& box, const AuditLookup& lookup,
                              const VisaOptions& options, SkipReason* why) {
  SkipReason unused;
  SkipReason& reason = why != nullptr ? *why : unused;
  reason = SkipReason::kNoAudit;
  if (!lookup) return nullptr;
  const AuditRecord* r = lookup(AuditKeyOf(frame, box));
  if (r == nullptr) return nullptr;
  reason = SkipReason::kAuditStatus;
  if (r->status != AuditStatus::kValid && r->status != AuditStatus::kRepaired) return nullptr;
  // A fallback key names one frame already; only an instance's audit is broadcast.
  reason = SkipReason::kOtherFrame;
  if (!options.track_broadcast && !box.instance_token.empty() && !AuditFromFrame(*r, frame)) {
    return nullptr;
  }
  reason = SkipReason::kUsed;
  return r;
}

}  // namespace visa::trainer

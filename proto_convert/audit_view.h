// The views of an audit a read RPC can ask for (visa.v1.AuditView): every field, or what a
// trainer reads. The training view is an allow-list: a field added to AuditRecord later stays
// out of it until it is named here.
//
//   VISA_RETURN_IF_ERROR(CheckView(req.view(), "view"));     // INVALID_ARGUMENT if unknown
//   v1::AuditRecord slim = InView(full, v1::AUDIT_VIEW_TRAINING);
//
// Kept by the training view: crop.audit_key, instance_token, scene_token, sample_token,
// frame_index, box_index, annotation_class (what trainer/audit_match.h and the priors use);
// the canonical audit without `reason`; status. Everything the losses, grounding and the
// reliability weights read (trainer/visa_losses.h, trainer/grounding.h).
//
// Thread safety: pure functions.
#ifndef VISA_PROTO_CONVERT_AUDIT_VIEW_H_
#define VISA_PROTO_CONVERT_AUDIT_VIEW_H_

#include <string>

#include "core/status.h"
#include "visa/v1/audit_service.pb.h"

namespace visa::proto_convert {

// INVALID_ARGUMENT "<field>: unknown value N (0 = AUDIT_VIEW_UNSPECIFIED, the full view; ...)"
// for a value this build does not know.
Status CheckView(int view, const std::string& field);

// `full` as `view` shows it (a copy of `full` for AUDIT_VIEW_FULL and AUDIT_VIEW_UNSPECIFIED).
// `view` must be known.
v1::AuditRecord InView(const v1::AuditRecord& full, v1::AuditView view);

}  // namespace visa::proto_convert

#endif  // VISA_PROTO_CONVERT_AUDIT_VIEW_H_

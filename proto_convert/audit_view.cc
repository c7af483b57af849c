#include "proto_convert/audit_view.h"

namespace visa::proto_convert {

Status CheckView(int view, const std::string& field) {
  if (v1::AuditView_IsValid(view)) return Status::Ok();
  return Status::InvalidArgument(
      field + ": unknown value " + std::to_string(view) +
      " (0 = AUDIT_VIEW_UNSPECIFIED, the full view; 1 = AUDIT_VIEW_FULL; "
      "2 = AUDIT_VIEW_TRAINING)");
}

v1::AuditRecord InView(const v1::AuditRecord& full, v1::AuditView view) {
  if (view != v1::AUDIT_VIEW_TRAINING) return full;
  v1::AuditRecord out;
  const v1::CropRecord& c = full.crop();
  v1::CropRecord* oc = out.mutable_crop();
  oc->set_audit_key(c.audit_key());
  oc->set_instance_token(c.instance_token());
  oc->set_scene_token(c.scene_token());
  oc->set_sample_token(c.sample_token());
  oc->set_frame_index(c.frame_index());
  oc->set_box_index(c.box_index());
  if (c.has_annotation_class()) oc->set_annotation_class(c.annotation_class());
  if (full.has_audit()) {
    *out.mutable_audit() = full.audit();
    out.mutable_audit()->clear_reason();
  }
  out.set_status(full.status());
  return out;
}

}  // namespace visa::proto_convert

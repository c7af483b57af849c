#include "core/record_limits.h"

#include <initializer_list>
#include <optional>
#include <string>

#include "core/view_key.h"

namespace visa {
namespace {

Status BadField(std::string_view field, const std::string& what) {
  return Status::InvalidArgument(std::string(field) + ": " + what);
}

bool IsKeyChar(char c) {
  return (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == '.' ||
         c == '_' || c == ':' || c == '/' || c == '-';
}

std::string Join(std::string_view where, std::string_view field) {
  return where.empty() ? std::string(field) : std::string(where) + "." + std::string(field);
}

// One row of the table: a field's bytes and its limit.
struct FieldBytes {
  std::string_view value;
  size_t max;
  const char* field;
};

Status CheckLengths(std::initializer_list<FieldBytes> fields, std::string_view where) {
  for (const FieldBytes& f : fields) {
    VISA_RETURN_IF_ERROR(ValidateFieldLength(f.value, f.max, Join(where, f.field)));
  }
  return Status::Ok();
}

std::string_view OrEmpty(const std::optional<std::string>& s) {
  return s ? std::string_view(*s) : std::string_view();
}

}  // namespace

Status ValidateFieldLength(std::string_view value, size_t max_bytes, std::string_view field) {
  if (value.size() <= max_bytes) return Status::Ok();
  return BadField(
      field, std::to_string(value.size()) + " bytes, the limit is " + std::to_string(max_bytes));
}

Status ValidateAuditKey(std::string_view key, std::string_view field) {
  if (key.empty()) return BadField(field, "empty");
  if (key.size() > kMaxAuditKeyLength) {
    return BadField(field, "longer than " + std::to_string(kMaxAuditKeyLength) + " characters (" +
                               std::to_string(key.size()) + ")");
  }
  // A further view's key is its instance's key and "#v<k>" (core/view_key.h).
  const std::string_view base = InstanceKeyOfKey(key);
  if (base.empty()) return BadField(field, "a view suffix without an instance key");
  for (size_t i = 0; i < base.size(); ++i) {
    if (!IsKeyChar(base[i])) {
      return BadField(field, "character " + std::to_string(i) +
                                 " is not one of A-Z a-z 0-9 . _ : / - (keys are instance tokens "
                                 "or <scene_token>/<frame_index>/<box_index>, a further view's "
                                 "with #v1 .. #v7)");
    }
  }
  return Status::Ok();
}

Status CheckCropLimits(const CropRecord& c, std::string_view where) {
  return CheckLengths({{c.audit_key, kMaxAuditKeyLength, "audit_key"},
                       {c.instance_key, kMaxAuditKeyLength, "instance_key"},
                       {c.instance_token, kMaxTokenFieldBytes, "instance_token"},
                       {c.annotation_token, kMaxTokenFieldBytes, "annotation_token"},
                       {c.scene_token, kMaxTokenFieldBytes, "scene_token"},
                       {c.sample_token, kMaxTokenFieldBytes, "sample_token"},
                       {c.scene_name, kMaxNameFieldBytes, "scene_name"},
                       {c.camera, kMaxNameFieldBytes, "camera"},
                       {c.category_name, kMaxNameFieldBytes, "category_name"},
                       {c.visibility_token, kMaxNameFieldBytes, "visibility_token"},
                       {c.image_path, kMaxImagePathBytes, "image_path"},
                       {c.image_hash, kMaxImageHashBytes, "image_hash"}},
                      where);
}

Status CheckRecordLimits(const AuditRecord& r, std::string_view where) {
  VISA_RETURN_IF_ERROR(CheckCropLimits(r.crop, Join(where, "crop")));
  const CanonicalAudit& a = r.audit;
  if (a.confusions && a.confusions->size() > kMaxConfusions) {
    return BadField(Join(where, "audit.possible_confusions"), std::to_string(a.confusions->size()) +
                                                                  " entries, the limit is " +
                                                                  std::to_string(kMaxConfusions));
  }
  if (r.repairs.size() > kMaxRepairs) {
    return BadField(
        Join(where, "repairs"),
        std::to_string(r.repairs.size()) + " entries, the limit is " + std::to_string(kMaxRepairs));
  }
  for (size_t i = 0; i < r.repairs.size(); ++i) {
    VISA_RETURN_IF_ERROR(ValidateFieldLength(r.repairs[i], kMaxRepairBytes,
                                             Join(where, "repairs[" + std::to_string(i) + "]")));
  }
  return CheckLengths({{OrEmpty(a.subtype), kMaxAuditTextBytes, "audit.subtype"},
                       {OrEmpty(a.reason), kMaxAuditTextBytes, "audit.reason"},
                       {r.error, kMaxErrorBytes, "error"},
                       {r.raw_response, kMaxRawResponseBytes, "raw_response"},
                       {r.finish_reason, kMaxRunFieldBytes, "finish_reason"},
                       {r.model, kMaxRunFieldBytes, "model"},
                       {r.prompt_version, kMaxRunFieldBytes, "prompt_version"},
                       {r.endpoint, kMaxRunFieldBytes, "endpoint"}},
                      where);
}

}  // namespace visa

#include "server/crop_intake.h"

#include "core/record_json.h"
#include "core/shard.h"
#include "proto_convert/proto_convert.h"

namespace visa::server {

StatusOr<CropRecord> CheckSubmittedCrop(const v1::SubmitCropsRequest& crop,
                                        const audit::Limits& limits) {
  if (!crop.has_record()) return Status::InvalidArgument("record: missing");
  const v1::CropRecord& r = crop.record();
  VISA_RETURN_IF_ERROR(ValidateAuditKey(r.audit_key(), "record.audit_key"));
  const struct {
    const std::string& value;
    size_t max;
    const char* field;
  } fields[] = {
      {r.instance_token(), kMaxTokenFieldBytes, "record.instance_token"},
      {r.annotation_token(), kMaxTokenFieldBytes, "record.annotation_token"},
      {r.scene_token(), kMaxTokenFieldBytes, "record.scene_token"},
      {r.sample_token(), kMaxTokenFieldBytes, "record.sample_token"},
      {r.scene_name(), kMaxNameFieldBytes, "record.scene_name"},
      {r.camera(), kMaxNameFieldBytes, "record.camera"},
      {r.category_name(), kMaxNameFieldBytes, "record.category_name"},
      {r.visibility_token(), kMaxNameFieldBytes, "record.visibility_token"},
      {r.image_path(), kMaxImagePathBytes, "record.image_path"},
      {r.image_hash(), kMaxImageHashBytes, "record.image_hash"},
  };
  for (const auto& f : fields) VISA_RETURN_IF_ERROR(ValidateFieldLength(f.value, f.max, f.field));
  StatusOr<CropRecord> rec = proto_convert::FromProto(crop.record());
  if (!rec.ok()) return rec.status().WithContext("record");
  int w = 0, h = 0;
  VISA_RETURN_IF_ERROR(audit::ValidateCropImage(crop.image(), limits, "image", &w, &h));
  std::string hash = Hex64(Fnv1a64(crop.image()));
  if (rec->image_hash.empty()) {
    rec->image_hash = hash;
  } else if (rec->image_hash != hash) {
    return Status::InvalidArgument("record.image_hash: '" + rec->image_hash.substr(0, 32) +
                                   "' does not match the image (Fnv1a64 " + hash + ")");
  }
  if ((rec->crop_width != 0 && rec->crop_width != w) ||
      (rec->crop_height != 0 && rec->crop_height != h)) {
    return Status::InvalidArgument(
        "record.crop_width/crop_height: " + std::to_string(rec->crop_width) + "x" +
        std::to_string(rec->crop_height) + " but the image is " + std::to_string(w) + "x" +
        std::to_string(h));
  }
  rec->crop_width = w;
  rec->crop_height = h;
  return rec;
}

}  // namespace visa::server

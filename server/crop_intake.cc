#include "server/crop_intake.h"

#include "core/record_json.h"
#include "core/shard.h"
#include "server/proto_convert.h"

namespace visa::server {

StatusOr<CropRecord> CheckSubmittedCrop(const v1::Crop& crop, const Limits& limits) {
  if (!crop.has_record()) return Status::InvalidArgument("record: missing");
  VISA_RETURN_IF_ERROR(ValidateAuditKey(crop.record().audit_key(), "record.audit_key"));
  StatusOr<CropRecord> rec = FromProto(crop.record());
  if (!rec.ok()) return rec.status().WithContext("record");
  int w = 0, h = 0;
  VISA_RETURN_IF_ERROR(ValidateCropImage(crop.image(), limits, "image", &w, &h));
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

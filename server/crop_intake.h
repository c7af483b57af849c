// The checks a crop streamed to SubmitCrops passes before it is queued: a valid audit key,
// string fields within their limits (audit/limits.h), an image that decodes as JPEG or PNG
// within the limits, and a record that agrees with the image (its hash and, when given, its
// size).
//
//   StatusOr<CropRecord> r = CheckSubmittedCrop(crop, limits);
//   // INVALID_ARGUMENT naming the field: "record.audit_key: empty", "image: ...",
//   // "record.image_hash: does not match the image (...)"
//
// On success the record's image_hash is set (computed when it was empty) and crop_width /
// crop_height are the decoded size. Thread safety: pure function.
#ifndef VISA_SERVER_CROP_INTAKE_H_
#define VISA_SERVER_CROP_INTAKE_H_

#include "audit/limits.h"
#include "core/records.h"
#include "core/status.h"
#include "visa/v1/audit_service.pb.h"

namespace visa::server {

StatusOr<CropRecord> CheckSubmittedCrop(const v1::SubmitCropsRequest& crop,
                                        const audit::Limits& limits);

}  // namespace visa::server

#endif  // VISA_SERVER_CROP_INTAKE_H_

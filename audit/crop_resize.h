// A crop image over a pixel budget, resized before it is sent to the VLM (`--vlm-max-crop-pixels`
// of `visa audit` and `visa serve`, key vlm.max_crop_pixels; off by default, as in the paper):
// decoded, resized to core/pixel_budget.h's size (same aspect ratio) with area interpolation,
// and encoded again in its own format (JPEG quality 90, or PNG). A crop within the budget, or a
// budget of 0, comes back as it is without being decoded (its header gives the size). What is
// stored in the bank is never changed: only the request carries the smaller image.
//
//   Status s = ResizeToPixelBudget(640 * 640, &jpeg);   // jpeg: the image to send
//
// Errors: INVALID_ARGUMENT naming what is wrong when the image's header cannot be read or the
// image does not decode (the intake has checked it, so this means a damaged bank row); the
// image is left as it was then.
// Thread safety: pure function.
#ifndef VISA_AUDIT_CROP_RESIZE_H_
#define VISA_AUDIT_CROP_RESIZE_H_

#include <cstdint>
#include <string>

#include "core/status.h"

namespace visa::audit {

Status ResizeToPixelBudget(int64_t max_pixels, std::string* image);

}  // namespace visa::audit

#endif  // VISA_AUDIT_CROP_RESIZE_H_

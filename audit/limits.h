// Input limits of the audit service and the checks that enforce them. Every failure is
// INVALID_ARGUMENT whose message starts with the field it is about ("audit_keys[3]: ...").
//
//   Limits lim;                        // the defaults of docs/service.md
//   Status s = ValidateAuditKey(key, "audit_key");
//   Status s = ValidateCropImage(bytes, lim, "image");
//
// Thread safety: pure functions (the image check has its own decoder). The image check costs
// CPU (up to ~0.3 s for a 4096x4096 JPEG at the scan limit, ~0.5 s for a 16-bit PNG of that
// size, on an idle core): the server runs it on threads of its own (limits.image_check_threads).
#ifndef VISA_AUDIT_LIMITS_H_
#define VISA_AUDIT_LIMITS_H_

#include <cstdint>
#include <string>
#include <string_view>

#include "core/record_limits.h"
#include "core/status.h"

namespace visa::audit {

struct Limits {
  int64_t max_message_bytes = 16 << 20;  // gRPC send and receive, per message
  int64_t max_image_bytes = 8 << 20;     // one crop's encoded image
  int64_t max_image_pixels = 4096 * 4096;
  int64_t max_jpeg_scans = 100;     // scans of one JPEG (a progressive one has about 10)
  int64_t image_check_threads = 2;  // threads that decode submitted images, apart from gRPC's
  int64_t max_batch_keys = 1024;    // BatchGetAudits
  int64_t max_page_size = 1000;     // ListAudits records per page
  // SubmitCrops streams open at once; one more is RESOURCE_EXHAUSTED. An admin's streams do not
  // count here (only in its token's share): when writers hold every slot, an admin gets in.
  int64_t max_submit_streams = 8;
  // SubmitCrops streams one token may hold open, so that one client cannot take every slot.
  int64_t max_submit_streams_per_token = 4;
  // A SubmitCrops stream that sends no message for this long is closed (DEADLINE_EXCEEDED; what
  // it sent is queued), so that an idle or vanished client gives its slot back.
  int64_t submit_idle_timeout_s = 60;
  // WatchProgress streams one token may hold open; one more is RESOURCE_EXHAUSTED.
  int64_t max_watchers_per_token = 32;
  // Bytes of checked crops a SubmitCrops stream holds before it queues them in the bank (at
  // least max_image_bytes, so that any crop fits): the memory an unfinished stream can keep.
  int64_t max_stream_buffer_bytes = 8 << 20;
};

inline constexpr int64_t kMaxImageSide = 65535;  // JPEG's own maximum; bounds a PNG's rows

// The record limits (kMaxAuditKeyLength, kMaxTokenFieldBytes, ... and ValidateAuditKey,
// ValidateFieldLength) are core/record_limits.h's: the same table the bank enforces.

// Non-empty, at most limits.max_image_bytes, a JPEG or PNG by signature whose header size is
// at most limits.max_image_pixels (and kMaxImageSide a side), checked before any decoding,
// and which then decodes completely and cleanly (audit/image_check.h: no libjpeg warning, at
// most limits.max_jpeg_scans scans). On success *width and *height (when given) are its size.
Status ValidateCropImage(std::string_view bytes, const Limits& limits, std::string_view field,
                         int* width = nullptr, int* height = nullptr);

}  // namespace visa::audit

#endif  // VISA_AUDIT_LIMITS_H_

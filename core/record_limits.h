// The one table of limits of a stored audit record, and its check. Every writer of the bank
// enforces it (the server's intake, the worker's commit, `visa import`, `visa merge`: storage's
// validation runs CheckRecordLimits on every record it writes), and every reader relies on it
// (the bank's packed decoder refuses more than kMaxConfusions confusions; a record within these
// limits fits a gRPC message of the default 16 MiB in its full view). docs/audit_model.md lists
// the same table.
//
//   Status s = CheckRecordLimits(record, "line 12");  // "line 12: raw_response: 20971520 bytes,
//                                                     //  the limit is 1048576"
//
// Errors: INVALID_ARGUMENT whose message starts with `where` (when not empty) and the field.
// Thread safety: pure functions.
#ifndef VISA_CORE_RECORD_LIMITS_H_
#define VISA_CORE_RECORD_LIMITS_H_

#include <cstddef>
#include <string_view>

#include "core/records.h"
#include "core/status.h"

namespace visa {

// Keys: an instance token or "<scene_token>/<frame_index>/<box_index>", a further view's with
// "#v1" .. "#v7" (core/view_key.h).
inline constexpr size_t kMaxAuditKeyLength = 256;
// Crop record strings.
inline constexpr size_t kMaxTokenFieldBytes = 256;  // instance, annotation, scene, sample tokens
inline constexpr size_t kMaxNameFieldBytes = 256;   // scene_name, camera, category_name, ...
inline constexpr size_t kMaxImagePathBytes = 4096;  // image_path (PATH_MAX)
inline constexpr size_t kMaxImageHashBytes = 64;    // image_hash (16 hex digits when valid)
// Audit record strings and lists.
inline constexpr size_t kMaxConfusions = 64;             // possible_confusions entries
inline constexpr size_t kMaxRawResponseBytes = 1 << 20;  // raw_response (vlm.max_response_bytes
                                                         // may not exceed it)
inline constexpr size_t kMaxErrorBytes = 64 << 10;       // error
inline constexpr size_t kMaxRepairs = 256;               // repairs entries
inline constexpr size_t kMaxRepairBytes = 4096;          // one repair
inline constexpr size_t kMaxAuditTextBytes = 4096;       // subtype, reason
inline constexpr size_t kMaxRunFieldBytes = 4096;  // model, prompt_version, endpoint, finish_reason

// At most max_bytes bytes: "<field>: 10485760 bytes, the limit is 256".
Status ValidateFieldLength(std::string_view value, size_t max_bytes, std::string_view field);

// 1..kMaxAuditKeyLength characters from [A-Za-z0-9._:/-], a further view's with its "#v<k>".
Status ValidateAuditKey(std::string_view key, std::string_view field);

// Every string and list of `r` (its crop included) within the table above. The message names
// `where` and the field: "where.audit.possible_confusions: 65 entries, the limit is 64".
Status CheckRecordLimits(const AuditRecord& r, std::string_view where);
// The crop's part of it (`where` names the crop, e.g. "crops[3].crop").
Status CheckCropLimits(const CropRecord& c, std::string_view where);

}  // namespace visa

#endif  // VISA_CORE_RECORD_LIMITS_H_

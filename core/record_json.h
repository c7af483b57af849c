// JSON forms of the shared records: the crop manifest line, the canonical audit and the audit
// record (JSONL export line). Lossless: FromJson(ToJson(x)) == x for every field.
//
// The canonical audit uses the model answer's own field names (nuScenes_class,
// class_confidence, ...) with null for an invalid field, so that canonicalizing the JSON of a
// canonical audit gives the same audit back.
//
// Errors: FromJson returns INVALID_ARGUMENT naming the first bad field ("crop.tight_box: ...").
// Thread safety: pure functions.
#ifndef VISA_CORE_RECORD_JSON_H_
#define VISA_CORE_RECORD_JSON_H_

#include <nlohmann/json.hpp>
#include <string>
#include <string_view>

#include "core/records.h"
#include "core/status.h"

namespace visa {

nlohmann::json CropRecordToJson(const CropRecord& c);
StatusOr<CropRecord> CropRecordFromJson(const nlohmann::json& j);

nlohmann::json CanonicalAuditToJson(const CanonicalAudit& a);
// Strict: the exact shape CanonicalAuditToJson writes (not a model answer; use canonicalize).
StatusOr<CanonicalAudit> CanonicalAuditFromJson(const nlohmann::json& j);

// {"audit_key":..., "crop":{...}, "audit":{...}, "status":"valid", ...}
nlohmann::json AuditRecordToJson(const AuditRecord& r);
StatusOr<AuditRecord> AuditRecordFromJson(const nlohmann::json& j);

// One line of JSONL (no trailing newline) and its parse; errors name the field.
std::string AuditRecordToJsonLine(const AuditRecord& r);
StatusOr<AuditRecord> AuditRecordFromJsonLine(std::string_view line);
std::string CropRecordToJsonLine(const CropRecord& c);
StatusOr<CropRecord> CropRecordFromJsonLine(std::string_view line);

// 16 lowercase hex digits.
std::string Hex64(uint64_t v);

}  // namespace visa

#endif  // VISA_CORE_RECORD_JSON_H_

// Conversion between the core records (core/records.h) and their visa.v1 protobuf messages.
//
//   visa::v1::AuditRecord pb;
//   ToProto(record, &pb);                      // never fails
//   StatusOr<AuditRecord> back = FromProto(pb);  // == record
//
// ToProto writes every field; a field of the canonical audit that is std::nullopt is left
// absent. FromProto checks what the wire format cannot: enum values in range, all 10
// attributes present (or none), at most 3 confusions; errors are INVALID_ARGUMENT naming the field
// ("crop.annotation_class: unknown value 42"). A round trip ToProto -> FromProto is lossless.
//
// Thread safety: pure functions.
#ifndef VISA_PROTO_CONVERT_PROTO_CONVERT_H_
#define VISA_PROTO_CONVERT_PROTO_CONVERT_H_

#include <optional>

#include "core/records.h"
#include "core/status.h"
#include "visa/v1/audit_service.pb.h"

namespace visa::proto_convert {

// Enum mappings. The proto's UNSPECIFIED values have no core counterpart (nullopt).
v1::ObjectClass ToProto(ObjectClass c);
std::optional<ObjectClass> FromProto(v1::ObjectClass c);
v1::Visibility ToProto(Visibility v);
std::optional<Visibility> FromProto(v1::Visibility v);
v1::AuditStatus ToProto(AuditStatus s);
std::optional<AuditStatus> FromProto(v1::AuditStatus s);

void ToProto(const CropRecord& in, v1::CropRecord* out);
StatusOr<CropRecord> FromProto(const v1::CropRecord& in);

void ToProto(const CanonicalAudit& in, v1::CanonicalAudit* out);
StatusOr<CanonicalAudit> FromProto(const v1::CanonicalAudit& in);

void ToProto(const AuditRecord& in, v1::AuditRecord* out);
// As above, moving the record's strings instead of copying them (`in` is left valid but
// unspecified): what the query path uses for records it read only to send.
void ToProto(AuditRecord&& in, v1::AuditRecord* out);
StatusOr<AuditRecord> FromProto(const v1::AuditRecord& in);

}  // namespace visa::proto_convert

#endif  // VISA_PROTO_CONVERT_PROTO_CONVERT_H_

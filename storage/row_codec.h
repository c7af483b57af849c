// How a CropRecord and an AuditRecord map onto the `items` table (schema.h), and the constant
// SQL built from those column lists. Fields the bank filters, indexes or counts on are real
// columns; the rest of each record is one packed blob (storage/packed.h) so that a row is
// small and a lookup reads few columns. The codec is lossless: ReadRecord after binding gives
// back every field, including which optional fields were absent.
//
// Thread safety: pure functions over a statement the caller owns. Internal to storage/.
#ifndef VISA_STORAGE_ROW_CODEC_H_
#define VISA_STORAGE_ROW_CODEC_H_

#include <string>

#include "core/records.h"
#include "core/status.h"
#include "storage/sqlite_db.h"

namespace visa::storage::internal {

// Number of parameters BindCrop / BindAudit use (= columns in CropColumns / AuditColumns).
inline constexpr int kCropParams = 8;
inline constexpr int kAuditParams = 8;

// "scene_token, sample_token, annotation_class, image_hash, crop, instance_key, view_rank,
// priority" and
// "status, cls, confidence, confusion_mask, visibility, reliability, completed_ms, audit".
const std::string& CropColumns();
const std::string& AuditColumns();

// SELECT of a full record: audit_key, attempts, error, created_ms, crop..., audit...
// followed by " FROM items".
const std::string& SelectRecordSql();
// Reads a row of SelectRecordSql() (columns from 0). DATA_LOSS for an undecodable row.
StatusOr<AuditRecord> ReadRecord(const Stmt& s);
// Reads the crop columns starting at column `first` (audit_key given).
StatusOr<CropRecord> ReadCrop(const Stmt& s, int first, const std::string& audit_key);

// Binds the crop fields to parameters first .. first + kCropParams - 1, packing the blob into
// *packed. Nothing is copied: `c` and *packed must stay alive and unchanged until the statement
// has been stepped (a writer packs every row of a batch through the same two buffers).
void BindCrop(Stmt& s, int first, const CropRecord& c, std::string* packed);
// Binds the audit fields to parameters first .. first + kAuditParams - 1; as BindCrop.
void BindAudit(Stmt& s, int first, const AuditRecord& r, std::string* packed);

// "?a, ?a+1, ..., ?b" and "col1 = excluded.col1, ..." helpers for building constant SQL.
std::string Placeholders(int first, int count);
std::string ExcludedAssignments(const std::string& columns);
std::string NullAssignments(const std::string& columns);
std::string ParamAssignments(const std::string& columns, int first);

// Checks what a bank needs of a record before it is written: a non-empty key, enum values in
// range, finite numbers. INVALID_ARGUMENT naming the field, with `where` as prefix
// ("audits[2]").
Status ValidateForStorage(const AuditRecord& r, const std::string& where);
Status ValidateCrop(const CropRecord& c, const std::string& where);

}  // namespace visa::storage::internal

#endif  // VISA_STORAGE_ROW_CODEC_H_

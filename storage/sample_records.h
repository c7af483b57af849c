// Realistic audit records for tests, benchmarks and crash-test children: nuScenes-like tokens
// (32 hex digits), a ~600-byte raw model answer, repairs now and then, every optional field
// exercised (some invalid). Deterministic for a given seed and index.
//
//   AuditRecord r = SampleAudit(/*seed=*/7, /*i=*/42);
//   AuditRecord mine = SampleAudit(my_crops[3], /*i=*/3);  // audits of a test's own crops
//   std::string jpeg = SampleJpeg(/*i=*/42);      // bytes with a JPEG start marker
//
// Thread safety: pure functions. Test/benchmark support only (library visa::storage_testing).
#ifndef VISA_STORAGE_SAMPLE_RECORDS_H_
#define VISA_STORAGE_SAMPLE_RECORDS_H_

#include <cstdint>
#include <string>

#include "core/records.h"

namespace visa::storage {

// The record of object `i`: key = a 32-hex token derived from (seed, i); about 20 objects per
// sample and 40 samples per scene.
AuditRecord SampleAudit(uint64_t seed, int64_t i);
// The audit of a test's own crop (object `i` of its data set) by a model that agrees with the
// annotation: the class is the crop's annotation_class, valid or repaired, never invalid.
AuditRecord SampleAudit(const CropRecord& crop, int64_t i);
// The crop of object `i` (same key and tokens as SampleAudit), image_hash of SampleJpeg(i).
CropRecord SampleCrop(uint64_t seed, int64_t i);
// A small fake JPEG (FF D8 ... FF D9) unique to (seed, i), `size` bytes.
std::string SampleJpeg(uint64_t seed, int64_t i, size_t size = 2048);

}  // namespace visa::storage

#endif  // VISA_STORAGE_SAMPLE_RECORDS_H_

// Canonicalization of a VLM answer into the audit tuple (docs/audit_model.md, "The audit").
//
//   Canonicalized c = Canonicalize(content, finish_reason, CanonicalizeOptions{});
//   switch (c.status) {
//     case AuditStatus::kValid:    ...  // every field as the prompt asked; c.repairs empty
//     case AuditStatus::kRepaired: ...  // usable; c.repairs says what was changed or missing
//     case AuditStatus::kInvalid:  ...  // c.error says why; c.audit holds what could be read
//   }
//   CanonicalizeInto(content, finish_reason, options, &record);  // fills an AuditRecord
//
// Steps: invalid UTF-8 is replaced by U+FFFD; the JSON object is found (core/extract_json.h);
// each field is read by the rules of docs/canonicalization.md: names through the tables of
// core/answer_vocabulary.h, numbers clipped to [0, 1] (percentages for confidences), confusions
// in three shapes, attributes in any spelling or as a list, strings cleaned and truncated. A
// field that cannot be used is nullopt ("unknown", never a default) with a repair saying why.
//
// Status: kInvalid when no JSON object can be used (truncated, none, malformed) or when
// nuScenes_class is missing or not one of the 10 classes (every VISA loss needs it); otherwise
// kValid when no repair was needed and kRepaired when some was. kFailed is never produced here.
//
// Idempotent: canonicalizing the JSON of a canonical audit (CanonicalAuditToJson) gives the same
// audit. Cost: one strict JSON parse plus table lookups (bench/canonicalize_bench; no allocation
// beyond the parse and the output on the valid path).
//
// Thread safety: pure functions; safe to call from any number of threads.
#ifndef VISA_CORE_CANONICALIZE_H_
#define VISA_CORE_CANONICALIZE_H_

#include <cstddef>
#include <nlohmann/json.hpp>
#include <string>
#include <string_view>
#include <vector>

#include "core/records.h"

namespace visa {

// Documented string limits (bytes of UTF-8; truncation never splits a character).
inline constexpr size_t kDefaultMaxSubtypeBytes = 64;
inline constexpr size_t kDefaultMaxReasonBytes = 300;

struct CanonicalizeOptions {
  // The confidence given to a confusion named without one (a list of names, or an entry whose
  // confidence is missing or unusable). Low on purpose: an unquantified confusion is weak
  // evidence. Must be in [0, 1].
  double default_confusion_confidence = 0.1;
  size_t max_subtype_bytes = kDefaultMaxSubtypeBytes;
  size_t max_reason_bytes = kDefaultMaxReasonBytes;
};

struct Canonicalized {
  AuditStatus status = AuditStatus::kInvalid;
  CanonicalAudit audit;
  std::vector<std::string> repairs;  // in the order made; empty when kValid
  std::string error;                 // why kInvalid; "" otherwise
};

// `content` is the model's message text as received (any bytes); finish_reason as the endpoint
// reported it ("stop", "length", or "" when unknown).
Canonicalized Canonicalize(std::string_view content, std::string_view finish_reason,
                           const CanonicalizeOptions& options = {});

// The field rules alone, on an already parsed answer object (not an object: kInvalid).
Canonicalized CanonicalizeAnswer(const nlohmann::ordered_json& answer,
                                 const CanonicalizeOptions& options = {});

// Canonicalize, then store audit, status, repairs and error in *record, with raw_response =
// content (byte for byte) and finish_reason. Other fields of *record are left as they are.
void CanonicalizeInto(std::string_view content, std::string_view finish_reason,
                      const CanonicalizeOptions& options, AuditRecord* record);

}  // namespace visa

#endif  // VISA_CORE_CANONICALIZE_H_

// libFuzzer target over extraction + canonicalization (core/canonicalize.h): any bytes as a model
// answer. Beyond "no crash, no sanitizer report", it checks what every output must hold, and
// traps when it does not:
//   - numbers in [0, 1]; at most 3 confusions, distinct (the audited class may be one);
//   - subtype / reason valid UTF-8 within their limits;
//   - status agrees with error and repairs;
//   - idempotence: canonicalizing the canonical JSON gives the same audit;
//   - finish_reason "length" is always invalid.
// Built by the `fuzz` preset (clang, VISA_FUZZ=ON); CI runs it for a bounded time
// (deploy/run-tests.sh). Seeds: tests/fuzz/corpus/canonicalize/.
#include <cstddef>
#include <cstdint>
#include <string_view>

#include "core/audit_ranges.h"
#include "core/canonicalize.h"
#include "core/record_json.h"
#include "core/utf8.h"

namespace {

void Check(bool ok) {
  if (!ok) __builtin_trap();
}

void CheckCanonical(const visa::Canonicalized& c) {
  const visa::CanonicalAudit& a = c.audit;
  // The documented ranges: the same check the bank and the losses apply (core/audit_ranges.h).
  Check(visa::CheckAuditRanges(a, "audit").ok());
  if (a.subtype) Check(visa::IsValidUtf8(*a.subtype) && a.subtype->size() <= 64);
  if (a.reason) Check(visa::IsValidUtf8(*a.reason) && a.reason->size() <= 300);
  Check((c.status == visa::AuditStatus::kInvalid) == !c.error.empty());
  Check((c.status == visa::AuditStatus::kValid) == c.repairs.empty() || !c.error.empty());
  Check(c.status != visa::AuditStatus::kFailed);
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string_view content(reinterpret_cast<const char*>(data), size);
  const visa::Canonicalized c = visa::Canonicalize(content, "stop");
  CheckCanonical(c);
  if (c.status != visa::AuditStatus::kInvalid) {
    const visa::Canonicalized again =
        visa::Canonicalize(visa::CanonicalAuditToJson(c.audit).dump(), "stop");
    Check(again.audit == c.audit);
  }
  const visa::Canonicalized cut = visa::Canonicalize(content, "length");
  Check(cut.status == visa::AuditStatus::kInvalid);
  return 0;
}

// The records the bank test child writes, shared with the tests that check them.
#ifndef VISA_TESTS_BANK_CHILD_KEYS_H_
#define VISA_TESTS_BANK_CHILD_KEYS_H_

#include <cstdint>
#include <string>

#include "core/records.h"
#include "storage/sample_records.h"

namespace visa::testing {

inline std::string ChildKey(const std::string& prefix, int64_t batch, int64_t i) {
  return prefix + "-" + std::to_string(batch) + "-" + std::to_string(i);
}

// A realistic record whose key and raw response name (prefix, batch, i).
inline AuditRecord ChildAudit(const std::string& prefix, int64_t batch, int64_t i) {
  AuditRecord r = storage::SampleAudit(static_cast<uint64_t>(batch), i);
  r.crop.audit_key = r.crop.instance_token = ChildKey(prefix, batch, i);
  r.raw_response = "answer for " + r.crop.audit_key + " " + r.raw_response.substr(0, 500);
  return r;
}

// Whether a record read back is one the child wrote, whole.
inline bool IsChildAudit(const AuditRecord& r) {
  return r.raw_response.rfind("answer for " + r.key() + " ", 0) == 0 &&
         r.crop.instance_token == r.key() && r.model == "Qwen/Qwen3-VL-8B-Instruct";
}

}  // namespace visa::testing

#endif  // VISA_TESTS_BANK_CHILD_KEYS_H_

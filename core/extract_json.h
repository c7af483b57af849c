// Finding the answer's JSON object in a model's text (docs/audit_model.md, "The audit").
//
// Accepted shapes, all without guessing:
//   {"nuScenes_class": "car", ...}                       plain JSON
//   ```json\n{...}\n```                                  a Markdown fence (Qwen VL's habit)
//   Here is the audit: {...} Hope this helps.            prose before or after
//   <think>...</think>\n{...}                            only the text after the last </think>
//   {...} {...}                                          the first complete top-level object
// A candidate is a balanced {...} span (string- and escape-aware); the first one that parses as
// strict JSON (RFC 8259) is the answer. A span that does not parse (prose such as "{see above}")
// is skipped as a whole, so an object nested in it is never mistaken for the answer.
//
// Refused, with the reason (INVALID_ARGUMENT), never repaired by guessing:
//   finish_reason "length"                               "truncated: finish_reason=length ..."
//   an object that opens and never closes                "truncated: the JSON object never ..."
//   no text, no '{', or no candidate that parses      "empty answer" / "no JSON object ..." /
//                                                        "no valid JSON object ..."
//   nesting deeper than kMaxJsonDepth                    "JSON nested deeper than ..."
// One repair is made: raw control characters (U+0000..U+001F) inside a JSON string, which strict
// JSON forbids and models emit (a literal newline in "reason"), become spaces; the count is
// returned so the caller can list the repair.
//
// The text must be valid UTF-8 (see core/utf8.h RepairUtf8); invalid bytes fail the parse.
// Runs in time linear in the text. Thread safety: pure function.
#ifndef VISA_CORE_EXTRACT_JSON_H_
#define VISA_CORE_EXTRACT_JSON_H_

#include <cstddef>
#include <nlohmann/json.hpp>
#include <string_view>

#include "core/status.h"

namespace visa {

inline constexpr int kMaxJsonDepth = 32;

struct ExtractedJson {
  nlohmann::ordered_json object;  // the parsed top-level object, keys in document order
  size_t begin = 0;               // its byte span [begin, end) in the text
  size_t end = 0;
  int control_chars_replaced = 0;  // raw control characters in strings turned into spaces
};

StatusOr<ExtractedJson> ExtractJsonObject(std::string_view text, std::string_view finish_reason);

}  // namespace visa

#endif  // VISA_CORE_EXTRACT_JSON_H_

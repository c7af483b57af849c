// The blind audit prompt sent with every crop, its version, and the JSON Schema of the answer.
//
// The text is the paper's core prompt (Appendix, "Blind VLM audit prompt") followed by the exact
// list of required JSON fields and attribute keys (docs/audit_model.md), so that a model can answer
// without guessing. The ground-truth class is never part of it (a blind audit).
//
//   const AuditPrompt& p = AuditPrompt::Get();
//   request["messages"][0]["content"][1]["text"] = p.text;
//   record.prompt_version = p.version;                     // 16 hex digits
//   request["response_format"] = {{"type", "json_schema"},
//       {"json_schema", {{"name", "visa_audit"}, {"schema", p.JsonSchema()}}}};
//
// The version is Hex64(Fnv1a64(text)): any change of the text changes it, so audits made with
// different prompts can be told apart in the bank. Tests pin it; change the pin consciously.
//
// Thread safety: Get() returns an immutable object built once (thread-safe static init).
#ifndef VISA_CORE_PROMPT_H_
#define VISA_CORE_PROMPT_H_

#include <nlohmann/json.hpp>
#include <string>

namespace visa {

class AuditPrompt {
 public:
  // The prompt of this build.
  static const AuditPrompt& Get();

  const std::string text;     // the whole user text sent beside the crop image
  const std::string version;  // Hex64(Fnv1a64(text))

  // A JSON Schema (draft 2020-12 subset that vLLM and OpenAI structured output accept) of the
  // answer: every field required, classes and visibility as enums, attributes keyed by the
  // prompt's spelling ("vehicle-like", ...), numbers in [0, 1], at most three confusions.
  nlohmann::json JsonSchema() const;

 private:
  explicit AuditPrompt(std::string t);
};

}  // namespace visa

#endif  // VISA_CORE_PROMPT_H_

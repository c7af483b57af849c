#include "core/prompt.h"

#include "core/answer_vocabulary.h"
#include "core/canonicalize.h"
#include "core/record_json.h"
#include "core/shard.h"
#include "core/taxonomy.h"

namespace visa {
namespace {

// "a, b, c" of every object class, in the fixed order.
std::string ClassList() {
  std::string s;
  for (int i = 0; i < kNumObjectClasses; ++i) {
    if (i > 0) s += ", ";
    s += ObjectClassName(ObjectClassAt(i));
  }
  return s;
}

std::string BuildText() {
  const std::string classes = ClassList();
  // The paper's core prompt, verbatim (Appendix, "Blind VLM audit prompt").
  std::string t =
      "You are auditing a small crop from a vehicle surround-view camera.\n"
      "Choose only from this closed-set class list:\n" +
      classes +
      ".\n"
      "Your task is not to write a caption.\n"
      "Output an instance-level taxonomy and visual-factor audit using only visible crop "
      "evidence: the most likely closed-set class, confidence, up to three plausible confusion "
      "classes, a visual subtype, binary visual attributes useful for 3D semantic occupancy, "
      "visual reliability, visibility, motion likelihood, and one short visual reason.\n"
      "Do not use scene context.\n"
      "For visibility, use clear when the class is identifiable from the crop, partial when the "
      "crop is truncated, occluded, tiny, or blurred but still contains class evidence, and poor "
      "when the crop is too ambiguous to identify from visual evidence.\n"
      "Output only one JSON object with the required fields.\n"
      "\n"
      // The exact field specification (docs/audit_model.md, "The audit").
      "Required JSON fields (all of them, in one JSON object, no other text):\n"
      "- \"nuScenes_class\": one of " +
      classes +
      ".\n"
      "- \"class_confidence\": a number from 0 to 1.\n"
      "- \"possible_confusions\": a list of up to three objects {\"class\": one of the classes "
      "above other than nuScenes_class, \"confidence\": a number from 0 to 1}; [] when none.\n"
      "- \"subtype\": a short visual subtype of a few words (at most " +
      std::to_string(kDefaultMaxSubtypeBytes) +
      " characters).\n"
      "- \"attributes\": an object with exactly these keys, each true or false, true only when "
      "supported by visible evidence: ";
  for (int i = 0; i < kNumAttributes; ++i) {
    if (i > 0) t += ", ";
    t += "\"";
    t += AttributePromptName(AttributeAt(i));
    t += "\"";
  }
  t += ".\n"
       "- \"motion_likelihood\": a number from 0 to 1, how likely the object is moving.\n"
       "- \"visibility\": one of \"clear\", \"partial\", \"poor\".\n"
       "- \"visual_reliability\": a number from 0 to 1, how reliable the visual evidence is.\n"
       "- \"reason\": one short sentence of visual evidence (at most " +
       std::to_string(kDefaultMaxReasonBytes) + " characters).\n";
  return t;
}

nlohmann::json UnitNumber() { return {{"type", "number"}, {"minimum", 0}, {"maximum", 1}}; }

nlohmann::json ClassEnum() {
  nlohmann::json e = nlohmann::json::array();
  for (int i = 0; i < kNumObjectClasses; ++i) e.push_back(ObjectClassName(ObjectClassAt(i)));
  return {{"type", "string"}, {"enum", e}};
}

}  // namespace

AuditPrompt::AuditPrompt(std::string t) : text(std::move(t)), version(Hex64(Fnv1a64(text))) {}

const AuditPrompt& AuditPrompt::Get() {
  static const AuditPrompt kPrompt(BuildText());
  return kPrompt;
}

nlohmann::json AuditPrompt::JsonSchema() const {
  using nlohmann::json;
  json attr_props = json::object();
  json attr_required = json::array();
  for (int i = 0; i < kNumAttributes; ++i) {
    std::string name(AttributePromptName(AttributeAt(i)));
    attr_props[name] = {{"type", "boolean"}};
    attr_required.push_back(name);
  }
  json confusion = {{"type", "object"},
                    {"properties", {{"class", ClassEnum()}, {"confidence", UnitNumber()}}},
                    {"required", json::array({"class", "confidence"})},
                    {"additionalProperties", false}};
  json props = {
      {"nuScenes_class", ClassEnum()},
      {"class_confidence", UnitNumber()},
      {"possible_confusions", {{"type", "array"}, {"items", confusion}, {"maxItems", 3}}},
      {"subtype", {{"type", "string"}, {"maxLength", kDefaultMaxSubtypeBytes}}},
      {"attributes",
       {{"type", "object"},
        {"properties", attr_props},
        {"required", attr_required},
        {"additionalProperties", false}}},
      {"motion_likelihood", UnitNumber()},
      {"visibility", {{"type", "string"}, {"enum", json::array({"clear", "partial", "poor"})}}},
      {"visual_reliability", UnitNumber()},
      {"reason", {{"type", "string"}, {"maxLength", kDefaultMaxReasonBytes}}},
  };
  json required = json::array();
  for (const char* f : kAnswerFields) required.push_back(f);
  return {{"type", "object"},
          {"properties", props},
          {"required", required},
          {"additionalProperties", false}};
}

}  // namespace visa

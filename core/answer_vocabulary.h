// The words a model may use in an audit answer, and what they mean: the nine answer fields and
// their aliases, the class synonyms, the attribute key spellings and the visibility synonyms.
// The tables are data (answer_vocabulary.cc) and documented in docs/canonicalization.md (a test
// keeps the two in step).
//
// Every lookup first normalizes the word (NormalizeName): ASCII letters lowercased, every run of
// characters other than letters, digits and '.' becomes one '_', and '_' / '.' are trimmed at
// both ends. So "Traffic-Cone ", "traffic cone" and "TRAFFIC_CONE" all read "traffic_cone".
// Class lookups also accept English plurals ("buses", "lorries", "traffic cones").
//
//   ClassFromAnyName("Pickup Truck")        -> ObjectClass::kTruck
//   AttributeFromAnyName("Vehicle like")    -> Attribute::kVehicleLike
//   VisibilityFromAnyName("partly visible") -> Visibility::kPartial
//   AnswerFieldFromAnyName("confidence")    -> AnswerField::kClassConfidence
//
// Thread safety: immutable tables; pure functions.
#ifndef VISA_CORE_ANSWER_VOCABULARY_H_
#define VISA_CORE_ANSWER_VOCABULARY_H_

#include <array>
#include <optional>
#include <span>
#include <string>
#include <string_view>

#include "core/taxonomy.h"

namespace visa {

// The required fields of an answer, in the prompt's order.
enum class AnswerField : uint8_t {
  kClass = 0,
  kClassConfidence,
  kConfusions,
  kSubtype,
  kAttributes,
  kMotionLikelihood,
  kVisibility,
  kReliability,
  kReason,
};
inline constexpr int kNumAnswerFields = 9;
// The exact names the prompt asks for ("nuScenes_class", ...), indexed by AnswerField.
inline constexpr std::array<const char*, kNumAnswerFields> kAnswerFields = {
    "nuScenes_class",    "class_confidence", "possible_confusions", "subtype", "attributes",
    "motion_likelihood", "visibility",       "visual_reliability",  "reason"};
inline std::string_view AnswerFieldName(AnswerField f) {
  return kAnswerFields[static_cast<int>(f)];
}

// The normalized form of a word (see above); "" for a word longer than kMaxNameBytes.
inline constexpr size_t kMaxNameBytes = 64;
std::string NormalizeName(std::string_view raw);

std::optional<ObjectClass> ClassFromAnyName(std::string_view raw);
std::optional<Attribute> AttributeFromAnyName(std::string_view raw);
std::optional<Visibility> VisibilityFromAnyName(std::string_view raw);
std::optional<AnswerField> AnswerFieldFromAnyName(std::string_view raw);

// The tables themselves (normalized words), for documentation and tests.
struct ClassSynonym {
  std::string_view word;
  ObjectClass cls;
};
struct AttributeSpelling {
  std::string_view word;
  Attribute attribute;
};
struct VisibilitySynonym {
  std::string_view word;
  Visibility visibility;
};
struct FieldAlias {
  std::string_view word;
  AnswerField field;
};
std::span<const ClassSynonym> ClassSynonyms();
std::span<const AttributeSpelling> AttributeSpellings();
std::span<const VisibilitySynonym> VisibilitySynonyms();
std::span<const FieldAlias> FieldAliases();

}  // namespace visa

#endif  // VISA_CORE_ANSWER_VOCABULARY_H_

#include "core/canonicalize.h"

#include <algorithm>
#include <cmath>

#include "core/answer_vocabulary.h"
#include "core/canonical_values.h"
#include "core/extract_json.h"
#include "core/utf8.h"

namespace visa {
namespace {

using canonical_internal::Json;
using canonical_internal::Notes;
using canonical_internal::Num;
using canonical_internal::Quote;
using canonical_internal::ReadBool;
using canonical_internal::ReadText;
using canonical_internal::ReadUnit;
using canonical_internal::Scale;
using canonical_internal::Show;

constexpr size_t kMaxConfusions = 3;

std::string FieldName(AnswerField f) { return std::string(AnswerFieldName(f)); }

// nuScenes_class; on failure *why says what is wrong (the record is then invalid).
std::optional<ObjectClass> ReadClass(const Json* v, Notes& notes, std::string* why) {
  const std::string field = FieldName(AnswerField::kClass);
  if (v == nullptr) {
    *why = field + " missing";
    return std::nullopt;
  }
  if (!v->is_string()) {
    *why = field + (v->is_null() ? " is null" : " " + Show(*v) + " is not a string");
    return std::nullopt;
  }
  const std::string& s = v->get_ref<const std::string&>();
  std::optional<ObjectClass> c = ClassFromAnyName(s);
  if (!c) {
    *why = field + " " + Quote(s) + " is not one of the 10 classes";
    return std::nullopt;
  }
  if (ObjectClassName(*c) != s) {
    notes.push_back("class " + Quote(s) + " -> " + std::string(ObjectClassName(*c)));
  }
  return c;
}

// Keys accepted inside one {class, confidence} entry.
bool IsConfusionClassKey(std::string_view w) {
  return w == "class" || w == "name" || w == "label" || w == "nuscenes_class" || w == "category";
}
bool IsConfusionConfidenceKey(std::string_view w) {
  return w == "confidence" || w == "score" || w == "probability" || w == "prob" ||
         w == "likelihood";
}

class ConfusionReader {
 public:
  ConfusionReader(double default_confidence, Notes& notes)
      : default_(default_confidence), notes_(notes) {}

  // One entry: a class name and its confidence value (nullptr when none was given).
  void Add(std::string_view where, const Json& name, const Json* confidence) {
    if (!name.is_string()) {
      notes_.push_back(std::string(where) + " class " + Show(name) + " is not a name: dropped");
      return;
    }
    const std::string& s = name.get_ref<const std::string&>();
    std::optional<ObjectClass> c = ClassFromAnyName(s);
    if (!c) {
      notes_.push_back(std::string(where) + " " + Quote(s) + " is not a class: dropped");
      return;
    }
    const std::string canonical(ObjectClassName(*c));
    if (canonical != s) notes_.push_back(std::string(where) + " " + Quote(s) + " -> " + canonical);
    // The audited class itself is kept: the taxonomy target adds its confidence to that class
    // (s_c ∝ q 1[c = c_vlm] + sum gamma 1[c = c']), as the paper's formula reads.
    double conf = default_;
    if (confidence == nullptr || confidence->is_null()) {
      notes_.push_back(std::string(where) + " " + canonical +
                       " has no confidence: " + Num(default_) + " used");
    } else if (auto x = ReadUnit(*confidence, std::string(where) + ".confidence",
                                 Scale::kConfidence, notes_)) {
      conf = *x;
    } else {
      notes_.push_back(std::string(where) + " " + canonical +
                       " confidence unusable: " + Num(default_) + " used");
    }
    for (Confusion& e : list_) {
      if (e.cls == *c) {
        notes_.push_back(std::string(where) + " " + canonical +
                         " repeated: the highest confidence kept");
        e.confidence = std::max(e.confidence, conf);
        return;
      }
    }
    list_.push_back({*c, conf});
  }

  // At most three, the most confident (ties: the earlier), in the model's order.
  std::vector<Confusion> Finish() {
    if (list_.size() <= kMaxConfusions) return std::move(list_);
    notes_.push_back("possible_confusions: " + std::to_string(list_.size()) +
                     " classes given, the 3 most confident kept");
    std::vector<size_t> order(list_.size());
    for (size_t i = 0; i < order.size(); ++i) order[i] = i;
    std::stable_sort(order.begin(), order.end(), [this](size_t a, size_t b) {
      return list_[a].confidence > list_[b].confidence;
    });
    order.resize(kMaxConfusions);
    std::sort(order.begin(), order.end());
    std::vector<Confusion> kept;
    for (size_t i : order) kept.push_back(list_[i]);
    return kept;
  }

 private:
  double default_;
  Notes& notes_;
  std::vector<Confusion> list_;
};

std::optional<std::vector<Confusion>> ReadConfusions(const Json& v, double default_confidence,
                                                     Notes& notes) {
  const std::string field = FieldName(AnswerField::kConfusions);
  ConfusionReader reader(default_confidence, notes);
  if (v.is_array()) {
    for (size_t i = 0; i < v.size(); ++i) {
      const Json& e = v[i];
      const std::string where = field + "[" + std::to_string(i) + "]";
      if (e.is_string()) {
        reader.Add(where, e, nullptr);
        continue;
      }
      if (!e.is_object()) {
        notes.push_back(where + " " + Show(e) + " is not a confusion: dropped");
        continue;
      }
      const Json* name = nullptr;
      const Json* conf = nullptr;
      for (auto it = e.begin(); it != e.end(); ++it) {
        const std::string w = NormalizeName(it.key());
        if (name == nullptr && IsConfusionClassKey(w)) {
          name = &it.value();
          if (it.key() != "class")
            notes.push_back(where + " " + Quote(it.key()) + " read as class");
        } else if (conf == nullptr && IsConfusionConfidenceKey(w)) {
          conf = &it.value();
          if (it.key() != "confidence") {
            notes.push_back(where + " " + Quote(it.key()) + " read as confidence");
          }
        }
      }
      if (name == nullptr) {
        notes.push_back(where + " " + Show(e) + " has no class: dropped");
        continue;
      }
      reader.Add(where, *name, conf);
    }
    return reader.Finish();
  }
  if (v.is_object()) {
    notes.push_back(field + " given as a {class: confidence} map");
    for (auto it = v.begin(); it != v.end(); ++it) {
      reader.Add(field + "[" + Quote(it.key()) + "]", Json(it.key()), &it.value());
    }
    return reader.Finish();
  }
  notes.push_back(field + (v.is_null() ? " is null" : " " + Show(v) + " is not a list") +
                  ": invalid");
  return std::nullopt;
}

// The attribute vector u; nullopt when the field is unusable as a whole.
std::optional<std::array<bool, kNumAttributes>> ReadAttributes(const Json& v, Notes& notes) {
  std::array<bool, kNumAttributes> u{};
  std::array<bool, kNumAttributes> seen{};
  auto spelled = [&notes](std::string_view key, Attribute a) {
    if (key != AttributeKey(a) && key != AttributePromptName(a)) {
      notes.push_back("attribute key " + Quote(key) + " -> " + std::string(AttributeKey(a)));
    }
  };
  if (v.is_array()) {
    notes.push_back("attributes given as a list: the listed ones true, the others false");
    int known = 0;
    for (const Json& e : v) {
      std::optional<Attribute> a;
      if (e.is_string()) a = AttributeFromAnyName(e.get_ref<const std::string&>());
      if (!a) {
        notes.push_back("attributes: " + Show(e) + " is not an attribute: ignored");
        continue;
      }
      ++known;
      spelled(e.get_ref<const std::string&>(), *a);
      u[Index(*a)] = true;
    }
    if (!v.empty() && known == 0) {
      notes.push_back("attributes lists none of the 10 attributes: invalid");
      return std::nullopt;
    }
    return u;
  }
  if (!v.is_object()) {
    notes.push_back(std::string("attributes") +
                    (v.is_null() ? " is null" : " " + Show(v) + " is not an object") + ": invalid");
    return std::nullopt;
  }
  int known = 0;
  for (auto it = v.begin(); it != v.end(); ++it) {
    const std::string& key = it.key();
    std::optional<Attribute> a = AttributeFromAnyName(key);
    if (!a) {
      notes.push_back("attributes: unknown key " + Quote(key) + " ignored");
      continue;
    }
    const std::string canonical(AttributeKey(*a));
    if (seen[Index(*a)]) {
      notes.push_back("attributes: " + Quote(key) + " repeats " + canonical +
                      ": the first value kept");
      continue;
    }
    seen[Index(*a)] = true;
    ++known;
    spelled(key, *a);
    bool coerced = false;
    std::optional<bool> b = ReadBool(it.value(), &coerced);
    if (!b) {
      notes.push_back("attributes." + canonical + " " + Show(it.value()) + " unusable: false");
    } else if (coerced) {
      notes.push_back("attributes." + canonical + " " + Show(it.value()) + " read as " +
                      (*b ? "true" : "false"));
    }
    u[Index(*a)] = b.value_or(false);
  }
  if (known == 0) {
    notes.push_back("attributes has none of the 10 keys: invalid");
    return std::nullopt;
  }
  if (known < kNumAttributes) {
    std::string missing;
    for (int i = 0; i < kNumAttributes; ++i) {
      if (seen[i]) continue;
      if (!missing.empty()) missing += ", ";
      missing += AttributeKey(AttributeAt(i));
    }
    notes.push_back("attributes missing " + missing + ": false");
  }
  return u;
}

std::optional<Visibility> ReadVisibility(const Json& v, Notes& notes) {
  if (!v.is_string()) {
    notes.push_back(std::string("visibility") +
                    (v.is_null() ? " is null" : " " + Show(v) + " is not a string") + ": invalid");
    return std::nullopt;
  }
  const std::string& s = v.get_ref<const std::string&>();
  std::optional<Visibility> vis = VisibilityFromAnyName(s);
  if (!vis) {
    notes.push_back("visibility " + Quote(s) + " unknown: invalid");
    return std::nullopt;
  }
  if (VisibilityName(*vis) != s) {
    notes.push_back("visibility " + Quote(s) + " -> " + std::string(VisibilityName(*vis)));
  }
  return vis;
}

// Picks the value of each of the nine fields from the answer's keys (exact name first, then
// the first alias), noting aliases read and keys ignored.
std::array<const Json*, kNumAnswerFields> PickFields(const Json& answer, Notes& notes) {
  std::array<const Json*, kNumAnswerFields> value{};
  std::array<std::string_view, kNumAnswerFields> key{};
  std::vector<std::string_view> ignored;
  for (auto it = answer.begin(); it != answer.end(); ++it) {
    std::optional<AnswerField> f = AnswerFieldFromAnyName(it.key());
    if (!f) {
      notes.push_back("unknown field " + Quote(it.key()) + " ignored");
      continue;
    }
    const int i = static_cast<int>(*f);
    const bool exact = it.key() == kAnswerFields[i];
    if (value[i] == nullptr || (exact && key[i] != kAnswerFields[i])) {
      if (value[i] != nullptr) ignored.push_back(key[i]);
      value[i] = &it.value();
      key[i] = it.key();
    } else {
      ignored.push_back(it.key());
    }
  }
  for (std::string_view k : ignored) {
    notes.push_back("field " + Quote(k) + " ignored: " + FieldName(*AnswerFieldFromAnyName(k)) +
                    " given twice");
  }
  for (int i = 0; i < kNumAnswerFields; ++i) {
    if (value[i] != nullptr && key[i] != kAnswerFields[i]) {
      notes.push_back("field " + Quote(key[i]) + " read as " + kAnswerFields[i]);
    }
  }
  return value;
}

void CanonicalizeFields(const Json& answer, const CanonicalizeOptions& options,
                        Canonicalized* out) {
  Notes& notes = out->repairs;
  if (!answer.is_object()) {
    out->error = "the answer is not a JSON object";
    out->status = AuditStatus::kInvalid;
    return;
  }
  double default_conf = options.default_confusion_confidence;
  if (!(default_conf >= 0)) default_conf = 0;  // also NaN
  if (default_conf > 1) default_conf = 1;

  const auto fields = PickFields(answer, notes);
  auto get = [&fields](AnswerField f) { return fields[static_cast<int>(f)]; };
  auto missing = [&notes](AnswerField f) { notes.push_back(FieldName(f) + " missing"); };
  CanonicalAudit& a = out->audit;

  a.cls = ReadClass(get(AnswerField::kClass), notes, &out->error);
  auto unit = [&](AnswerField f, Scale scale, std::optional<double>* dst) {
    if (const Json* v = get(f)) {
      *dst = ReadUnit(*v, FieldName(f), scale, notes);
    } else {
      missing(f);
    }
  };
  auto text = [&](AnswerField f, size_t max_bytes, std::optional<std::string>* dst) {
    if (const Json* v = get(f)) {
      *dst = ReadText(*v, FieldName(f), max_bytes, notes);
    } else {
      missing(f);
    }
  };
  unit(AnswerField::kClassConfidence, Scale::kConfidence, &a.confidence);
  if (const Json* v = get(AnswerField::kConfusions)) {
    a.confusions = ReadConfusions(*v, default_conf, notes);
  } else {
    missing(AnswerField::kConfusions);
  }
  text(AnswerField::kSubtype, options.max_subtype_bytes, &a.subtype);
  if (const Json* v = get(AnswerField::kAttributes)) {
    a.attributes = ReadAttributes(*v, notes);
  } else {
    missing(AnswerField::kAttributes);
  }
  unit(AnswerField::kMotionLikelihood, Scale::kUnit, &a.motion_likelihood);
  if (const Json* v = get(AnswerField::kVisibility)) {
    a.visibility = ReadVisibility(*v, notes);
  } else {
    missing(AnswerField::kVisibility);
  }
  unit(AnswerField::kReliability, Scale::kUnit, &a.reliability);
  text(AnswerField::kReason, options.max_reason_bytes, &a.reason);

  if (!out->error.empty()) {
    out->status = AuditStatus::kInvalid;
  } else {
    out->status = notes.empty() ? AuditStatus::kValid : AuditStatus::kRepaired;
  }
}

}  // namespace

Canonicalized CanonicalizeAnswer(const nlohmann::ordered_json& answer,
                                 const CanonicalizeOptions& options) {
  Canonicalized out;
  CanonicalizeFields(answer, options, &out);
  return out;
}

Canonicalized Canonicalize(std::string_view content, std::string_view finish_reason,
                           const CanonicalizeOptions& options) {
  Canonicalized out;
  std::string repaired;
  std::string_view text = content;
  if (!IsValidUtf8(content)) {
    int replaced = 0;
    repaired = RepairUtf8(content, &replaced);
    text = repaired;
    out.repairs.push_back("invalid UTF-8: " + std::to_string(replaced) +
                          " sequences replaced by U+FFFD");
  }
  StatusOr<ExtractedJson> extracted = ExtractJsonObject(text, finish_reason);
  if (!extracted.ok()) {
    out.status = AuditStatus::kInvalid;
    out.error = extracted.status().message();
    return out;
  }
  if (extracted->control_chars_replaced > 0) {
    out.repairs.push_back(std::to_string(extracted->control_chars_replaced) +
                          " raw control characters inside JSON strings read as spaces");
  }
  CanonicalizeFields(extracted->object, options, &out);
  return out;
}

void CanonicalizeInto(std::string_view content, std::string_view finish_reason,
                      const CanonicalizeOptions& options, AuditRecord* record) {
  Canonicalized c = Canonicalize(content, finish_reason, options);
  record->audit = std::move(c.audit);
  record->status = c.status;
  record->repairs = std::move(c.repairs);
  record->error = std::move(c.error);
  record->raw_response.assign(content.data(), content.size());
  record->finish_reason.assign(finish_reason.data(), finish_reason.size());
}

}  // namespace visa

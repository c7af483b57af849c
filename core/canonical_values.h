// Internal to core/canonicalize: reading one JSON value of a model answer as a number in [0, 1],
// a cleaned string, a class name or a boolean, appending a repair note for every change made.
// Notes name the field as the caller passes it ("class_confidence", "possible_confusions[1]").
// See docs/canonicalization.md for the rules. Thread safety: pure functions.
#ifndef VISA_CORE_CANONICAL_VALUES_H_
#define VISA_CORE_CANONICAL_VALUES_H_

#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace visa::canonical_internal {

using Json = nlohmann::ordered_json;
using Notes = std::vector<std::string>;

// Whether a bare number in [2, 100] is read as a percentage (confidences only; see the docs).
enum class Scale { kConfidence, kUnit };

// Numbers and numeric strings ("0.8", " 0.8 ", "80%"), clipped to [0, 1]. nullopt (with a note)
// for booleans, null, objects, lists, non-numeric strings, NaN and infinities.
std::optional<double> ReadUnit(const Json& v, std::string_view field, Scale scale, Notes& notes);

// A string with control characters removed (tab, CR and LF become spaces) and cut to max_bytes
// at a character boundary. nullopt (with a note) for a non-string.
std::optional<std::string> ReadText(const Json& v, std::string_view field, size_t max_bytes,
                                    Notes& notes);

// true/false, 1/0, and the strings "true"/"false", "yes"/"no", "y"/"n", "1"/"0" in any case.
// nullopt (no note) for anything else.
std::optional<bool> ReadBool(const Json& v, bool* coerced);

// A short single-quoted rendering of a model string for notes: 'Construction Vehicle'.
std::string Quote(std::string_view s);
// A short rendering of any JSON value for notes: "high", true, {"a":1}.
std::string Show(const Json& v);
// The shortest text that reads back as x: 0.85, 1.3, 85.
std::string Num(double x);

}  // namespace visa::canonical_internal

#endif  // VISA_CORE_CANONICAL_VALUES_H_

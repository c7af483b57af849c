#include "core/canonical_values.h"

#include <charconv>
#include <cmath>

#include "core/answer_vocabulary.h"
#include "core/utf8.h"

namespace visa::canonical_internal {
namespace {

constexpr size_t kShowBytes = 40;

std::string_view TrimSpaces(std::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t')) s.remove_prefix(1);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t')) s.remove_suffix(1);
  return s;
}

std::string Prefixed(std::string_view field, std::string_view rest) {
  std::string s(field);
  s += rest;
  return s;
}

// Control characters: C0 (U+0000..U+001F), DEL (U+007F) and C1 (U+0080..U+009F, C2 80..C2 9F).
// Returns the byte length of the control character at s[i], or 0.
size_t ControlAt(std::string_view s, size_t i) {
  const unsigned char c = static_cast<unsigned char>(s[i]);
  if (c < 0x20 || c == 0x7F) return 1;
  if (c == 0xC2 && i + 1 < s.size()) {
    const unsigned char d = static_cast<unsigned char>(s[i + 1]);
    if (d >= 0x80 && d <= 0x9F) return 2;
  }
  return 0;
}

}  // namespace

std::string Num(double x) {
  char buf[32];
  auto r = std::to_chars(buf, buf + sizeof buf, x);
  return std::string(buf, r.ptr);
}

std::string Quote(std::string_view s) {
  std::string out = "'";
  std::string_view head = Utf8Prefix(s, kShowBytes);
  for (size_t i = 0; i < head.size(); ++i) {
    size_t n = ControlAt(head, i);
    if (n > 0) {
      out += '?';
      i += n - 1;
    } else {
      out += head[i];
    }
  }
  if (head.size() < s.size()) out += "...";
  out += "'";
  return out;
}

std::string Show(const Json& v) {
  std::string s = v.dump(-1, ' ', false, Json::error_handler_t::replace);
  if (s.size() <= kShowBytes) return s;
  std::string out(Utf8Prefix(s, kShowBytes));
  out += "...";
  return out;
}

std::optional<double> ReadUnit(const Json& v, std::string_view field, Scale scale, Notes& notes) {
  double x = 0;
  bool percent_sign = false;
  if (v.is_number()) {
    x = v.get<double>();
  } else if (v.is_string()) {
    std::string_view s = TrimSpaces(v.get_ref<const std::string&>());
    if (s.ends_with('%')) {
      percent_sign = true;
      s = TrimSpaces(s.substr(0, s.size() - 1));
    }
    auto r = std::from_chars(s.data(), s.data() + s.size(), x);
    if (s.empty() || r.ec != std::errc() || r.ptr != s.data() + s.size()) {
      notes.push_back(Prefixed(field, " " + Show(v) + " is not a number: invalid"));
      return std::nullopt;
    }
    if (!percent_sign && std::isfinite(x)) {
      notes.push_back(Prefixed(field, " " + Show(v) + " read as a number"));
    }
  } else if (v.is_null()) {
    notes.push_back(Prefixed(field, " is null: invalid"));
    return std::nullopt;
  } else {
    notes.push_back(Prefixed(field, " " + Show(v) + " is not a number: invalid"));
    return std::nullopt;
  }
  if (!std::isfinite(x)) {
    const std::string shown = v.is_string() ? Show(v) : Num(x);  // Show would print null
    notes.push_back(Prefixed(field, " " + shown + " is not a finite number: invalid"));
    return std::nullopt;
  }
  if (percent_sign || (scale == Scale::kConfidence && x >= 2 && x <= 100)) {
    const double p = x / 100;
    notes.push_back(Prefixed(
        field, " " + (percent_sign ? Show(v) : Num(x)) + " read as a percentage: " + Num(p)));
    x = p;
  }
  if (x > 1) {
    notes.push_back(Prefixed(field, " " + Num(x) + " clipped to 1"));
    x = 1;
  } else if (x < 0) {
    notes.push_back(Prefixed(field, " " + Num(x) + " clipped to 0"));
    x = 0;
  }
  return x + 0.0;  // -0 reads as 0
}

std::optional<std::string> ReadText(const Json& v, std::string_view field, size_t max_bytes,
                                    Notes& notes) {
  if (v.is_null()) {
    notes.push_back(Prefixed(field, " is null: invalid"));
    return std::nullopt;
  }
  if (!v.is_string()) {
    notes.push_back(Prefixed(field, " " + Show(v) + " is not a string: invalid"));
    return std::nullopt;
  }
  const std::string& s = v.get_ref<const std::string&>();
  std::string out;
  int controls = 0;
  size_t i = 0;
  // Fast path: copy once when there is no control character.
  while (i < s.size() && ControlAt(s, i) == 0) ++i;
  if (i == s.size()) {
    out = s;
  } else {
    out.reserve(s.size());
    out.append(s, 0, i);
    while (i < s.size()) {
      const size_t n = ControlAt(s, i);
      if (n == 0) {
        out += s[i++];
        continue;
      }
      ++controls;
      if (s[i] == '\t' || s[i] == '\n' || s[i] == '\r') out += ' ';
      i += n;
    }
    notes.push_back(Prefixed(field, ": " + std::to_string(controls) +
                                        " control characters removed (tab and newline as space)"));
  }
  if (out.size() > max_bytes) {
    out.resize(Utf8Prefix(out, max_bytes).size());
    notes.push_back(Prefixed(field, " truncated to " + std::to_string(max_bytes) + " bytes"));
  }
  return out;
}

std::optional<bool> ReadBool(const Json& v, bool* coerced) {
  *coerced = false;
  if (v.is_boolean()) return v.get<bool>();
  *coerced = true;
  if (v.is_number()) {
    const double x = v.get<double>();
    if (x == 1) return true;
    if (x == 0) return false;
    return std::nullopt;
  }
  if (v.is_string()) {
    const std::string w = NormalizeName(v.get_ref<const std::string&>());
    if (w == "true" || w == "yes" || w == "y" || w == "1") return true;
    if (w == "false" || w == "no" || w == "n" || w == "0") return false;
  }
  return std::nullopt;
}

}  // namespace visa::canonical_internal

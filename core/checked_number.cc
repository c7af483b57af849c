#include "core/checked_number.h"

#include <algorithm>
#include <cmath>
#include <sstream>

namespace visa {

std::optional<int64_t> Int64OfDouble(double d) {
  // 2^63 is exact as a double; every double in [-2^63, 2^63) converts without overflow.
  constexpr double kTwo63 = 9223372036854775808.0;
  if (!std::isfinite(d) || d < -kTwo63 || d >= kTwo63 || std::trunc(d) != d) return std::nullopt;
  return static_cast<int64_t>(d);
}

std::optional<int64_t> Int64OfJson(const nlohmann::json& v) {
  if (v.is_number_unsigned()) {
    const uint64_t u = v.get<uint64_t>();
    if (u > static_cast<uint64_t>(std::numeric_limits<int64_t>::max())) return std::nullopt;
    return static_cast<int64_t>(u);
  }
  if (v.is_number_integer()) return v.get<int64_t>();
  return std::nullopt;
}

std::optional<int> IntOfJson(const nlohmann::json& v) {
  std::optional<int64_t> x = Int64OfJson(v);
  return x ? NarrowInt<int>(*x) : std::nullopt;
}

std::optional<int64_t> MillisOfSeconds(double seconds, int64_t max_ms) {
  if (!std::isfinite(seconds) || seconds < 0) return std::nullopt;
  if (seconds > static_cast<double>(max_ms) / 1000.0) return std::nullopt;
  return std::min<int64_t>(max_ms, std::llround(seconds * 1000.0));
}

std::string OutsideRangeText(const std::string& value, int64_t lo, int64_t hi) {
  return value + " is outside [" + std::to_string(lo) + ", " + std::to_string(hi) + "]";
}

std::string ShortNumber(double v) {
  std::ostringstream o;
  o << v;
  return o.str();
}

}  // namespace visa

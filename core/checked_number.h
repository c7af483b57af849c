// Exact conversions of untrusted numbers into integers. A value read from a file, a config, a
// request or an answer (a nuScenes table field, a JSON record, a TOML key, an HTTP header) may
// be any double or any 64-bit integer; a plain static_cast into a narrower type is undefined
// for a double outside the target's range (1.5e47 into int64_t) and silently wraps an integer
// (2^32 + 3 into int gives 3). These return nullopt instead, so the caller can name the field.
//
//   Int64OfDouble(12.0)     -> 12        Int64OfDouble(1.5e47) -> nullopt
//   Int64OfDouble(12.5)     -> nullopt   NarrowInt<int>(int64_t{1} << 40) -> nullopt
//   Int64OfJson(json(2^64 - 1)) -> nullopt (an unsigned above INT64_MAX)
//   MillisOfSeconds(1e300)  -> nullopt   MillisOfSeconds(1.5) -> 1500
//
// Thread safety: pure functions.
#ifndef VISA_CORE_CHECKED_NUMBER_H_
#define VISA_CORE_CHECKED_NUMBER_H_

#include <cstdint>
#include <limits>
#include <optional>
#include <string>

#include <nlohmann/json.hpp>

namespace visa {

// `d` as an int64 when it is finite, integral and within int64's range; else nullopt.
std::optional<int64_t> Int64OfDouble(double d);

// `v` as T when T can hold it; else nullopt.
template <typename T>
std::optional<T> NarrowInt(int64_t v) {
  static_assert(std::numeric_limits<T>::is_integer);
  if constexpr (std::numeric_limits<T>::is_signed) {
    if (v < static_cast<int64_t>(std::numeric_limits<T>::min()) ||
        v > static_cast<int64_t>(std::numeric_limits<T>::max())) {
      return std::nullopt;
    }
  } else {
    if (v < 0 || static_cast<uint64_t>(v) > std::numeric_limits<T>::max()) return std::nullopt;
  }
  return static_cast<T>(v);
}

// A JSON integer (signed, or unsigned up to INT64_MAX) as an int64; nullopt for anything else
// (a string, a float, an unsigned above INT64_MAX). A float is not an integer here: callers that
// accept 12.0 use Int64OfDouble on it.
std::optional<int64_t> Int64OfJson(const nlohmann::json& v);

// A JSON integer that an int holds; nullopt for anything else (Int64OfJson, then NarrowInt).
std::optional<int> IntOfJson(const nlohmann::json& v);

// `seconds` (a timeout, a lease) in whole milliseconds, when it is finite, >= 0 and at most
// `max_ms`; else nullopt. The default bound is what an `int` of milliseconds holds (24.8 days).
std::optional<int64_t> MillisOfSeconds(double seconds,
                                       int64_t max_ms = std::numeric_limits<int32_t>::max());

// "X is outside [lo, hi]", for the errors of the callers above.
std::string OutsideRangeText(const std::string& value, int64_t lo, int64_t hi);

// A number as people write it ("0.5", "1e+300", "30"), not printf's "%f": for the messages
// that quote a value a config or a flag gave.
std::string ShortNumber(double v);

}  // namespace visa

#endif  // VISA_CORE_CHECKED_NUMBER_H_

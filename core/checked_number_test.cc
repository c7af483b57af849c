#include "core/checked_number.h"

#include <gtest/gtest.h>

#include <cmath>

namespace visa {
namespace {

TEST(CheckedNumberTest, Int64OfDoubleKeepsIntegralValuesInRange) {
  EXPECT_EQ(Int64OfDouble(12.0), 12);
  EXPECT_EQ(Int64OfDouble(-3.0), -3);
  EXPECT_EQ(Int64OfDouble(0.0), 0);
  EXPECT_EQ(Int64OfDouble(-9223372036854775808.0), std::numeric_limits<int64_t>::min());
  EXPECT_EQ(Int64OfDouble(1532402927647951.0), 1532402927647951);
}

TEST(CheckedNumberTest, Int64OfDoubleRefusesWhatInt64CannotHold) {
  EXPECT_EQ(Int64OfDouble(1.5324e47), std::nullopt);  // the value that made a fuzzer crash
  EXPECT_EQ(Int64OfDouble(9223372036854775808.0), std::nullopt);  // 2^63
  EXPECT_EQ(Int64OfDouble(-1e19), std::nullopt);
  EXPECT_EQ(Int64OfDouble(12.5), std::nullopt);
  EXPECT_EQ(Int64OfDouble(std::nan("")), std::nullopt);
  EXPECT_EQ(Int64OfDouble(INFINITY), std::nullopt);
  EXPECT_EQ(Int64OfDouble(-INFINITY), std::nullopt);
}

TEST(CheckedNumberTest, NarrowIntRefusesInsteadOfWrapping) {
  EXPECT_EQ(NarrowInt<int>((int64_t{1} << 32) + 3), std::nullopt);  // a cast would give 3
  EXPECT_EQ(NarrowInt<int>(int64_t{INT32_MAX} + 1), std::nullopt);
  EXPECT_EQ(NarrowInt<int>(int64_t{INT32_MIN} - 1), std::nullopt);
  EXPECT_EQ(NarrowInt<int>(INT32_MIN), INT32_MIN);
  EXPECT_EQ(NarrowInt<int>(-7), -7);
  EXPECT_EQ(NarrowInt<uint32_t>(-1), std::nullopt);
  EXPECT_EQ(NarrowInt<uint32_t>(int64_t{UINT32_MAX}), UINT32_MAX);
  EXPECT_EQ(NarrowInt<uint32_t>(int64_t{UINT32_MAX} + 1), std::nullopt);
  EXPECT_EQ(NarrowInt<uint8_t>(256), std::nullopt);
}

TEST(CheckedNumberTest, Int64OfJsonTakesIntegersOnly) {
  EXPECT_EQ(Int64OfJson(nlohmann::json(42)), 42);
  EXPECT_EQ(Int64OfJson(nlohmann::json(-42)), -42);
  EXPECT_EQ(Int64OfJson(nlohmann::json::parse("9223372036854775807")), INT64_MAX);
  EXPECT_EQ(Int64OfJson(nlohmann::json::parse("18446744073709551615")), std::nullopt);
  EXPECT_EQ(Int64OfJson(nlohmann::json::parse("9223372036854775808")), std::nullopt);
  EXPECT_EQ(Int64OfJson(nlohmann::json(1.0)), std::nullopt);
  EXPECT_EQ(Int64OfJson(nlohmann::json("1")), std::nullopt);
  EXPECT_EQ(Int64OfJson(nlohmann::json(nullptr)), std::nullopt);
}

TEST(CheckedNumberTest, IntOfJsonTakesIntegersAnIntHolds) {
  EXPECT_EQ(IntOfJson(nlohmann::json(-7)), -7);
  EXPECT_EQ(IntOfJson(nlohmann::json((int64_t{1} << 32) + 3)), std::nullopt);
  EXPECT_EQ(IntOfJson(nlohmann::json(3.0)), std::nullopt);
}

TEST(CheckedNumberTest, MillisOfSecondsIsBounded) {
  EXPECT_EQ(MillisOfSeconds(1.5), 1500);
  EXPECT_EQ(MillisOfSeconds(0), 0);
  EXPECT_EQ(MillisOfSeconds(1e300), std::nullopt);
  EXPECT_EQ(MillisOfSeconds(-1), std::nullopt);
  EXPECT_EQ(MillisOfSeconds(std::nan("")), std::nullopt);
  EXPECT_EQ(MillisOfSeconds(INFINITY), std::nullopt);
  EXPECT_EQ(MillisOfSeconds(2147483.647), 2147483647);
  EXPECT_EQ(MillisOfSeconds(2147483.648), std::nullopt);
  EXPECT_EQ(MillisOfSeconds(10, 5000), std::nullopt);
}

}  // namespace
}  // namespace visa

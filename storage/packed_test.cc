#include "storage/packed.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>

namespace visa::storage::internal {
namespace {

TEST(PackedTest, ValuesRoundTrip) {
  PackWriter w;
  const int64_t ints[] = {0,
                          1,
                          -1,
                          63,
                          -64,
                          1 << 20,
                          std::numeric_limits<int64_t>::min(),
                          std::numeric_limits<int64_t>::max()};
  for (int64_t v : ints) w.Int(v);
  w.UInt(std::numeric_limits<uint64_t>::max());
  w.Double(-0.0);
  w.Double(0.1);
  w.Double(std::numeric_limits<double>::denorm_min());
  w.Str("");
  w.Str(std::string("a\0b", 3));
  w.Byte(0xff);
  PackReader r(w.bytes());
  for (int64_t v : ints) {
    int64_t got = 7;
    ASSERT_TRUE(r.Int(&got));
    EXPECT_EQ(got, v);
  }
  uint64_t u = 0;
  ASSERT_TRUE(r.UInt(&u));
  EXPECT_EQ(u, std::numeric_limits<uint64_t>::max());
  double d = 1;
  ASSERT_TRUE(r.Double(&d));
  EXPECT_TRUE(std::signbit(d));
  ASSERT_TRUE(r.Double(&d));
  EXPECT_EQ(d, 0.1);
  ASSERT_TRUE(r.Double(&d));
  EXPECT_EQ(d, std::numeric_limits<double>::denorm_min());
  std::string s = "x";
  ASSERT_TRUE(r.Str(&s));
  EXPECT_EQ(s, "");
  ASSERT_TRUE(r.Str(&s));
  EXPECT_EQ(s, std::string("a\0b", 3));
  uint8_t b = 0;
  ASSERT_TRUE(r.Byte(&b));
  EXPECT_EQ(b, 0xff);
  EXPECT_TRUE(r.AtEnd());
  EXPECT_FALSE(r.Byte(&b));
}

TEST(PackedTest, TruncatedOrCorruptInputFailsWithoutReadingPastTheEnd) {
  PackWriter w;
  w.Str("hello world");
  w.Double(1.5);
  const std::string& full = w.bytes();
  for (size_t n = 0; n < full.size(); ++n) {
    PackReader r(std::string_view(full).substr(0, n));
    std::string s;
    double d = 0;
    EXPECT_FALSE(r.Str(&s) && r.Double(&d)) << n;
  }
  PackReader huge("\xff\xff\xff\xff\x0f");  // a length far beyond the input
  std::string s;
  EXPECT_FALSE(huge.Str(&s));
  PackReader endless("\x80\x80\x80\x80\x80\x80\x80\x80\x80\x80\x80");
  uint64_t u = 0;
  EXPECT_FALSE(endless.UInt(&u));
  int i = 0;
  PackWriter big;
  big.Int(int64_t{1} << 40);
  PackReader r(big.bytes());
  EXPECT_FALSE(r.Int(&i));  // out of int range
}

}  // namespace
}  // namespace visa::storage::internal

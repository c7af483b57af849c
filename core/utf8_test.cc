#include "core/utf8.h"

#include <gtest/gtest.h>

namespace visa {
namespace {

TEST(Utf8Test, ValidityFollowsTheStandard) {
  EXPECT_TRUE(IsValidUtf8(""));
  EXPECT_TRUE(IsValidUtf8("plain ascii"));
  EXPECT_TRUE(IsValidUtf8("caf\xc3\xa9 \xe2\x9c\x93 \xf0\x9f\x9a\x97"));  // é ✓ 🚗
  EXPECT_TRUE(IsValidUtf8("\xf4\x8f\xbf\xbf"));                           // U+10FFFF
  EXPECT_FALSE(IsValidUtf8("\xff"));
  EXPECT_FALSE(IsValidUtf8("\xc0\xaf"));          // overlong '/'
  EXPECT_FALSE(IsValidUtf8("\xe0\x80\xaf"));      // overlong 3-byte
  EXPECT_FALSE(IsValidUtf8("\xed\xa0\x80"));      // surrogate U+D800
  EXPECT_FALSE(IsValidUtf8("\xf4\x90\x80\x80"));  // above U+10FFFF
  EXPECT_FALSE(IsValidUtf8("\xc3"));              // cut
  EXPECT_FALSE(IsValidUtf8("\x80"));              // lone continuation
}

TEST(Utf8Test, RepairReplacesMaximalSubparts) {
  int n = -1;
  EXPECT_EQ(RepairUtf8("ok", &n), "ok");
  EXPECT_EQ(n, 0);
  EXPECT_EQ(RepairUtf8("a\xffz", &n), "a\xEF\xBF\xBDz");
  EXPECT_EQ(n, 1);
  // A cut 3-byte sequence is one maximal subpart: one U+FFFD, the next character survives.
  EXPECT_EQ(RepairUtf8("\xe2\x9c"
                       "A",
                       &n),
            "\xEF\xBF\xBD"
            "A");
  EXPECT_EQ(n, 1);
  // Surrogate bytes: each is its own subpart (ED is not followed by a valid second byte).
  EXPECT_EQ(RepairUtf8("\xed\xa0\x80", &n), "\xEF\xBF\xBD\xEF\xBF\xBD\xEF\xBF\xBD");
  EXPECT_EQ(n, 3);
  EXPECT_TRUE(IsValidUtf8(RepairUtf8("\xc0\xaf\xf8\x88\x80\x80\x80", &n)));
}

TEST(Utf8Test, PrefixNeverSplitsACharacter) {
  EXPECT_EQ(Utf8Prefix("h\xc3\xa9llo", 1), "h");
  EXPECT_EQ(Utf8Prefix("h\xc3\xa9llo", 2), "h");
  EXPECT_EQ(Utf8Prefix("h\xc3\xa9llo", 3), "h\xc3\xa9");
  EXPECT_EQ(Utf8Prefix("\xf0\x9f\x9a\x97", 3), "");
  EXPECT_EQ(Utf8Prefix("short", 64), "short");
}

}  // namespace
}  // namespace visa

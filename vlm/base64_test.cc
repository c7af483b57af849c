#include "vlm/base64.h"

#include <gtest/gtest.h>

#include <random>

namespace visa::vlm {
namespace {

TEST(Base64, Rfc4648Vectors) {
  const std::pair<const char*, const char*> cases[] = {{"", ""},
                                                       {"f", "Zg=="},
                                                       {"fo", "Zm8="},
                                                       {"foo", "Zm9v"},
                                                       {"foob", "Zm9vYg=="},
                                                       {"fooba", "Zm9vYmE="},
                                                       {"foobar", "Zm9vYmFy"}};
  for (const auto& [plain, coded] : cases) {
    EXPECT_EQ(Base64Encode(plain), coded);
    StatusOr<std::string> back = Base64Decode(coded);
    ASSERT_TRUE(back.ok()) << coded;
    EXPECT_EQ(*back, plain);
  }
}

TEST(Base64, RoundTripsBinary) {
  std::mt19937 rng(7);
  for (int n = 0; n < 300; n += 7) {
    std::string bytes(static_cast<size_t>(n), '\0');
    for (char& c : bytes) c = static_cast<char>(rng() & 0xFF);
    StatusOr<std::string> back = Base64Decode(Base64Encode(bytes));
    ASSERT_TRUE(back.ok());
    EXPECT_EQ(*back, bytes);
  }
}

TEST(Base64, AppendsToExistingText) {
  std::string s = "data:image/jpeg;base64,";
  Base64EncodeTo("foo", &s);
  EXPECT_EQ(s, "data:image/jpeg;base64,Zm9v");
}

TEST(Base64, RejectsBadInputNamingTheOffset) {
  StatusOr<std::string> bad = Base64Decode("Zm9v*mFy");
  ASSERT_FALSE(bad.ok());
  EXPECT_EQ(bad.status().code(), StatusCode::kInvalidArgument);
  EXPECT_NE(bad.status().message().find("offset 4"), std::string::npos);
  EXPECT_FALSE(Base64Decode("Zm9vY").ok());      // a lone 6-bit group
  EXPECT_FALSE(Base64Decode("Zg==Zg==").ok());   // data after padding
  EXPECT_TRUE(Base64Decode("Zm9v\nYmFy").ok());  // whitespace skipped
}

}  // namespace
}  // namespace visa::vlm

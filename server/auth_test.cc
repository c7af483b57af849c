#include "server/auth.h"

#include <gtest/gtest.h>

#include <fstream>

#include "tests/tooling/subprocess.h"

namespace visa::server {
namespace {

const std::string kReader = "reader-token-0123456789";
const std::string kWriter = "writer-token-0123456789";
const std::string kAdmin = "admin-token-0123456789ab";

TokenTable Table() {
  TokenTable t;
  EXPECT_TRUE(t.Add(kReader, Role::kReader).ok());
  EXPECT_TRUE(t.Add(kWriter, Role::kWriter).ok());
  EXPECT_TRUE(t.Add(kAdmin, Role::kAdmin).ok());
  return t;
}

std::string Bearer(const std::string& t) { return "Bearer " + t; }

TEST(AuthTest, RoleMatrix) {
  TokenTable t = Table();
  struct Case {
    std::string token;
    Role needed;
    StatusCode want;
  };
  const Case cases[] = {
      {kReader, Role::kReader, StatusCode::kOk},
      {kReader, Role::kWriter, StatusCode::kPermissionDenied},
      {kReader, Role::kAdmin, StatusCode::kPermissionDenied},
      {kWriter, Role::kReader, StatusCode::kOk},
      {kWriter, Role::kWriter, StatusCode::kOk},
      {kWriter, Role::kAdmin, StatusCode::kPermissionDenied},
      {kAdmin, Role::kReader, StatusCode::kOk},
      {kAdmin, Role::kWriter, StatusCode::kOk},
      {kAdmin, Role::kAdmin, StatusCode::kOk},
      {"unknown-token-0123456789", Role::kReader, StatusCode::kUnauthenticated},
      {kReader + "x", Role::kReader, StatusCode::kUnauthenticated},
      {kReader.substr(0, kReader.size() - 1), Role::kReader, StatusCode::kUnauthenticated},
  };
  for (const Case& c : cases) {
    Status s = t.Authorize(Bearer(c.token), c.needed);
    EXPECT_EQ(s.code(), c.want) << c.token << " needs " << RoleName(c.needed);
    EXPECT_EQ(s.message().find(c.token), std::string::npos) << "token leaked into the message";
  }
}

TEST(AuthTest, MissingOrMalformedHeaderIsUnauthenticated) {
  TokenTable t = Table();
  EXPECT_EQ(t.Authorize(std::nullopt, Role::kReader).code(), StatusCode::kUnauthenticated);
  EXPECT_EQ(t.Authorize("", Role::kReader).code(), StatusCode::kUnauthenticated);
  EXPECT_EQ(t.Authorize("Bearer ", Role::kReader).code(), StatusCode::kUnauthenticated);
  EXPECT_EQ(t.Authorize(kAdmin, Role::kReader).code(), StatusCode::kUnauthenticated);
  EXPECT_EQ(t.Authorize("Basic " + kAdmin, Role::kReader).code(), StatusCode::kUnauthenticated);
}

TEST(AuthTest, AllowUnauthenticatedLetsEveryoneBeAdmin) {
  TokenTable t;
  t.set_allow_unauthenticated(true);
  EXPECT_TRUE(t.Authorize(std::nullopt, Role::kAdmin).ok());
}

TEST(AuthTest, BadTokensAreRejectedWithoutEchoingThem) {
  TokenTable t;
  EXPECT_EQ(t.Add("short", Role::kReader).code(), StatusCode::kInvalidArgument);
  Status s = t.Add("has a space in it 0123456789", Role::kReader);
  EXPECT_EQ(s.code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(s.message().find("space in it"), std::string::npos);
}

TEST(AuthTest, TokensOfSixteenTo512CharactersInclusive) {
  TokenTable t;
  for (size_t n : {15, 16, 17, 511, 512, 513}) {
    const bool ok = n >= 16 && n <= 512;
    EXPECT_EQ(t.Add(std::string(n, 'k'), Role::kReader).ok(), ok) << n << " characters";
  }
  EXPECT_EQ(t.size(), 4u);
  EXPECT_TRUE(t.Authorize(Bearer(std::string(16, 'k')), Role::kReader).ok());
  EXPECT_EQ(t.Authorize(Bearer(std::string(15, 'k')), Role::kReader).code(),
            StatusCode::kUnauthenticated);
}

TEST(AuthTest, SameTokenTwiceKeepsTheHigherRole) {
  TokenTable t;
  ASSERT_TRUE(t.Add(kReader, Role::kReader).ok());
  ASSERT_TRUE(t.Add(kReader, Role::kAdmin).ok());
  EXPECT_EQ(t.size(), 1u);
  EXPECT_TRUE(t.Authorize(Bearer(kReader), Role::kAdmin).ok());
  // In the other order too: a lower role listed later does not demote the token.
  ASSERT_TRUE(t.Add(kWriter, Role::kWriter).ok());
  ASSERT_TRUE(t.Add(kWriter, Role::kReader).ok());
  EXPECT_EQ(t.size(), 2u);
  EXPECT_TRUE(t.Authorize(Bearer(kWriter), Role::kWriter).ok());
}

TEST(AuthTest, LoadFileSkipsCommentsAndNamesTheBadLine) {
  std::string dir = visa::testing::MakeTempDir("auth_test");
  std::string good = dir + "/good", bad = dir + "/bad", empty = dir + "/empty";
  std::ofstream(good) << "# readers\n\n" << kReader << "\n  " << kWriter << "  \r\n";
  std::ofstream(bad) << kReader << "\nshort\n";
  std::ofstream(empty) << "# nothing\n";
  TokenTable t;
  ASSERT_TRUE(t.LoadFile(good, Role::kReader).ok());
  EXPECT_EQ(t.size(), 2u);
  EXPECT_TRUE(t.Authorize(Bearer(kWriter), Role::kReader).ok());
  Status s = t.LoadFile(bad, Role::kReader);
  EXPECT_EQ(s.code(), StatusCode::kInvalidArgument);
  EXPECT_NE(s.message().find(bad + ":2"), std::string::npos) << s.message();
  EXPECT_EQ(t.LoadFile(empty, Role::kReader).code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(t.LoadFile(dir + "/absent", Role::kReader).code(), StatusCode::kNotFound);
}

TEST(AuthTest, ConstantTimeEqualsIsEquality) {
  EXPECT_TRUE(ConstantTimeEquals("", ""));
  EXPECT_TRUE(ConstantTimeEquals("abc", "abc"));
  EXPECT_FALSE(ConstantTimeEquals("abc", "abd"));
  EXPECT_FALSE(ConstantTimeEquals("abc", "ab"));
  EXPECT_FALSE(ConstantTimeEquals("ab", "abc"));
  EXPECT_FALSE(ConstantTimeEquals(std::string("a\0", 2), "a"));
}

// Limits per token (server/stream_slots.h) need to know who called: each token its own caller,
// every anonymous caller of allow_unauthenticated one.
TEST(AuthTest, AuthorizeNamesTheCaller) {
  TokenTable t = Table();
  int reader = -2, writer = -2;
  ASSERT_TRUE(t.Authorize(Bearer(kReader), Role::kReader, &reader).ok());
  ASSERT_TRUE(t.Authorize(Bearer(kWriter), Role::kReader, &writer).ok());
  EXPECT_GE(reader, 0);
  EXPECT_GE(writer, 0);
  EXPECT_NE(reader, writer);
  int again = -2;
  ASSERT_TRUE(t.Authorize(Bearer(kWriter), Role::kWriter, &again).ok());
  EXPECT_EQ(again, writer);
  TokenTable open;
  open.set_allow_unauthenticated(true);
  int anonymous = -2;
  ASSERT_TRUE(open.Authorize(std::nullopt, Role::kAdmin, &anonymous).ok());
  EXPECT_EQ(anonymous, TokenTable::kAnonymousCaller);
}

}  // namespace
}  // namespace visa::server

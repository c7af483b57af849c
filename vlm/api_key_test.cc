#include "vlm/api_key.h"

#include <gtest/gtest.h>
#include <stdlib.h>

#include <fstream>

namespace visa::vlm {
namespace {

std::string TempFile(const std::string& name, const std::string& text) {
  const char* dir = std::getenv("TMPDIR");
  std::string path =
      std::string(dir != nullptr ? dir : "/tmp") + "/" + name + std::to_string(::getpid());
  std::ofstream(path) << text;
  return path;
}

TEST(ApiKey, NoSourceMeansNoKey) {
  StatusOr<std::string> k = LoadApiKey("", "");
  ASSERT_TRUE(k.ok());
  EXPECT_EQ(*k, "");
}

TEST(ApiKey, FromEnvironmentTrimmed) {
  ::setenv("VISA_TEST_KEY_A", "  sk-abc123\n", 1);
  StatusOr<std::string> k = LoadApiKey("VISA_TEST_KEY_A", "");
  ASSERT_TRUE(k.ok());
  EXPECT_EQ(*k, "sk-abc123");
}

TEST(ApiKey, FromFileFirstLine) {
  std::string path = TempFile("visa_key_", "sk-file-key\nsecond line\n");
  StatusOr<std::string> k = LoadApiKey("", path);
  ASSERT_TRUE(k.ok());
  EXPECT_EQ(*k, "sk-file-key");
  std::remove(path.c_str());
}

TEST(ApiKey, ErrorsNameTheSourceNeverTheKey) {
  ::unsetenv("VISA_TEST_KEY_UNSET");
  StatusOr<std::string> unset = LoadApiKey("VISA_TEST_KEY_UNSET", "");
  ASSERT_FALSE(unset.ok());
  EXPECT_EQ(unset.status().code(), StatusCode::kInvalidArgument);
  EXPECT_NE(unset.status().message().find("VISA_TEST_KEY_UNSET"), std::string::npos);

  StatusOr<std::string> missing = LoadApiKey("", "/nonexistent/visa.key");
  ASSERT_FALSE(missing.ok());
  EXPECT_NE(missing.status().message().find("/nonexistent/visa.key"), std::string::npos);

  std::string empty = TempFile("visa_key_empty_", "\n");
  EXPECT_FALSE(LoadApiKey("", empty).ok());
  std::remove(empty.c_str());

  ::setenv("VISA_TEST_KEY_CTRL", "sk-\x01secret", 1);
  StatusOr<std::string> ctrl = LoadApiKey("VISA_TEST_KEY_CTRL", "");
  ASSERT_FALSE(ctrl.ok());
  EXPECT_EQ(ctrl.status().message().find("secret"), std::string::npos);

  EXPECT_FALSE(LoadApiKey("VISA_TEST_KEY_A", "/some/file").ok());
}

TEST(ApiKey, RedactUrlDropsCredentials) {
  EXPECT_EQ(RedactUrl("http://user:pw@host:8000/v1"), "http://host:8000/v1");
  EXPECT_EQ(RedactUrl("http://host:8000/v1"), "http://host:8000/v1");
  EXPECT_EQ(RedactUrl("https://host/v1?x=a@b"), "https://host/v1?x=a@b");
}

}  // namespace
}  // namespace visa::vlm

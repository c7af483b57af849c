#include "server/curl_info.h"

#include <gtest/gtest.h>

namespace visa::server {
namespace {

// The client needs the multi interface with HTTP/1.1 keep-alive (any 7.x) and HTTPS.
TEST(CurlInfoTest, LinkedCurlSpeaksHttps) {
  std::string v = CurlVersion();
  EXPECT_FALSE(v.empty());
  EXPECT_GE(std::stoi(v.substr(0, v.find('.'))), 7) << v;
  EXPECT_TRUE(CurlSupportsHttps());
}

}  // namespace
}  // namespace visa::server

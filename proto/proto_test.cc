#include <gtest/gtest.h>

#include "visa/v1/version.pb.h"

namespace {

TEST(ProtoTest, VersionInfoRoundTripsThroughTheWireFormat) {
  visa::v1::VersionInfo in;
  in.set_version("0.1.0");
  in.set_git_revision("abcdef");
  in.set_sqlite_version("3.40.1");
  std::string wire;
  ASSERT_TRUE(in.SerializeToString(&wire));
  visa::v1::VersionInfo out;
  ASSERT_TRUE(out.ParseFromString(wire));
  EXPECT_EQ(out.version(), "0.1.0");
  EXPECT_EQ(out.git_revision(), "abcdef");
  EXPECT_EQ(out.sqlite_version(), "3.40.1");
  EXPECT_TRUE(out.curl_version().empty());
}

TEST(ProtoTest, GarbageDoesNotParseAsVersionInfo) {
  visa::v1::VersionInfo out;
  EXPECT_FALSE(out.ParseFromString(std::string("\xff\xff\xff\xff", 4)));
}

}  // namespace

// The `visa` binary as a user runs it.
#include <gtest/gtest.h>

#include "tests/tooling/subprocess.h"

namespace {

using visa::testing::RunProcess;

TEST(CliTest, HelpListsCommandsAndExitsZero) {
  auto r = RunProcess({VISA_BIN, "--help"});
  EXPECT_EQ(r.exit_code, 0);
  EXPECT_NE(r.out.find("Commands:"), std::string::npos);
  EXPECT_NE(r.out.find("version"), std::string::npos);
}

TEST(CliTest, VersionNamesEveryLibrary) {
  auto r = RunProcess({VISA_BIN, "version"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  for (const char* lib : {"visa 0.1.0", "gRPC", "SQLite  3.", "OpenCV  4.", "libcurl 7."}) {
    EXPECT_NE(r.out.find(lib), std::string::npos) << lib << " missing in:\n" << r.out;
  }
  EXPECT_EQ(r.out.find("(git unknown)"), std::string::npos) << r.out;
}

TEST(CliTest, SubcommandHelpAndErrors) {
  auto help = RunProcess({VISA_BIN, "version", "--help"});
  EXPECT_EQ(help.exit_code, 0);
  EXPECT_NE(help.out.find("Example:"), std::string::npos);
  auto unknown = RunProcess({VISA_BIN, "frobnicate"});
  EXPECT_EQ(unknown.exit_code, 2);
  EXPECT_NE(unknown.err.find("unknown command 'frobnicate'"), std::string::npos);
  auto bad_flag = RunProcess({VISA_BIN, "version", "--bogus"});
  EXPECT_EQ(bad_flag.exit_code, 2);
  EXPECT_NE(bad_flag.err.find("unknown flag --bogus"), std::string::npos);
  auto none = RunProcess({VISA_BIN});
  EXPECT_EQ(none.exit_code, 2);
}

}  // namespace

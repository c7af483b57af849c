// The `visa` binary as a user runs it.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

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

TEST(CliTest, ManifestFlagGivenADirectory) {
  const std::string dir = visa::testing::MakeTempDir("visa_manifest_dir");
  // Without a manifest.jsonl inside: exit 1 saying what to give, for both commands.
  for (const char* cmd : {"submit", "audit"}) {
    std::vector<std::string> argv = {VISA_BIN, cmd, "--manifest", dir};
    if (std::string(cmd) == "submit") {
      argv.insert(argv.end(), {"--server", "127.0.0.1:1", "--token-file", dir + "/none.token"});
    } else {
      argv.insert(argv.end(), {"--vlm", "http://127.0.0.1:1/v1", "--bank", dir + "/bank"});
    }
    auto r = RunProcess(argv);
    EXPECT_EQ(r.exit_code, 1) << cmd << ": " << r.err;
    EXPECT_NE(r.err.find("is a directory without a manifest.jsonl"), std::string::npos) << r.err;
    EXPECT_FALSE(std::filesystem::exists(dir + "/bank")) << "nothing is created";
  }
  // With one: it is used, and said.
  std::ofstream(dir + "/manifest.jsonl") << "";
  auto r = RunProcess({VISA_BIN, "submit", "--manifest", dir, "--server", "127.0.0.1:1",
                       "--token-file", dir + "/none.token", "--timeout-s", "2"});
  EXPECT_NE(r.err.find("is a directory: using " + dir + "/manifest.jsonl"), std::string::npos)
      << r.err;
}

}  // namespace

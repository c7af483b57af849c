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

// Numbers a flag can hold (int64, double) that the command would have narrowed: a timeout of
// 1e300 s in milliseconds was undefined behaviour, 2^32 + 1 views wrapped to 1 and passed the
// [1, 8] check. Each is exit 2 naming the flag, before anything is opened.
TEST(CliTest, FlagValuesThatWouldWrapOrOverflowAreRefusedNamingTheFlag) {
  const std::string dir = visa::testing::MakeTempDir("visa_flag_range");
  const std::vector<std::string> base = {
      VISA_BIN, "audit",       "--manifest",      dir + "/none.jsonl",
      "--bank", dir + "/bank", "--vlm-endpoints", "http://127.0.0.1:1"};
  const std::vector<std::pair<std::vector<std::string>, std::string>> cases = {
      {{"--vlm-request-timeout-s", "1e300"}, "--vlm-request-timeout-s"},
      {{"--vlm-request-timeout-s", "nan"}, "--vlm-request-timeout-s"},
      {{"--vlm-max-attempts", "4294967297"}, "--vlm-max-attempts"},
      {{"--workers-lease-s", "9223372036854775807"}, "--workers-lease-s"},
      {{"--reaudit-below", "0.5", "--reaudit-max-views", "4294967297"}, "--reaudit-max-views"},
  };
  for (const auto& [extra, flag] : cases) {
    std::vector<std::string> argv = base;
    argv.insert(argv.end(), extra.begin(), extra.end());
    auto r = RunProcess(argv);
    EXPECT_EQ(r.exit_code, 2) << flag << ": " << r.err;
    EXPECT_NE(r.err.find(flag), std::string::npos) << r.err;
  }
  EXPECT_FALSE(std::filesystem::exists(dir + "/bank"));
  const std::vector<std::vector<std::string>> batch_cases = {
      {VISA_BIN, "import", "--bank", dir + "/b", "--in", dir + "/x.jsonl", "--bank-shards", "1",
       "--batch", "4294967297"},
      {VISA_BIN, "merge", "--out", dir + "/m", "--bank-shards", "1", "--batch", "4294967297",
       dir + "/b"}};
  for (const auto& argv : batch_cases) {
    auto r = RunProcess(argv);
    EXPECT_EQ(r.exit_code, 2) << argv[1] << ": " << r.err;
    EXPECT_NE(r.err.find("--batch"), std::string::npos) << argv[1] << ": " << r.err;
  }
}

TEST(CliTest, ManifestFlagGivenADirectory) {
  const std::string dir = visa::testing::MakeTempDir("visa_manifest_dir");
  // Without a manifest.jsonl inside: exit 1 saying what to give, for both commands.
  for (const char* cmd : {"submit", "audit"}) {
    std::vector<std::string> argv = {VISA_BIN, cmd, "--manifest", dir};
    if (std::string(cmd) == "submit") {
      argv.insert(argv.end(), {"--server", "127.0.0.1:1", "--token-file", dir + "/none.token"});
    } else {
      argv.insert(argv.end(),
                  {"--vlm-endpoints", "http://127.0.0.1:1/v1", "--bank", dir + "/bank"});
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

#include "cli/flags.h"

#include <gtest/gtest.h>

#include "cli/progress_bar.h"

namespace visa::cli {
namespace {

TEST(FlagsTest, ParsesEveryKindInBothSpellings) {
  std::string bank;
  int64_t threads = 2;
  double rate = 0.5;
  bool json = false;
  FlagSet f("visa x", "summary", "visa x --bank b");
  f.String("bank", &bank, "bank dir", true);
  f.Int("threads", &threads, "threads");
  f.Double("rate", &rate, "rate");
  f.Bool("json", &json, "json output");
  ASSERT_TRUE(f.Parse({"--bank", "b/", "--threads=8", "--rate", "0.25", "--json"}).ok());
  EXPECT_EQ(bank, "b/");
  EXPECT_EQ(threads, 8);
  EXPECT_DOUBLE_EQ(rate, 0.25);
  EXPECT_TRUE(json);
  EXPECT_TRUE(f.Given("threads"));
}

TEST(FlagsTest, ErrorsNameTheFlag) {
  std::string bank;
  int64_t threads = 2;
  FlagSet f("visa x", "summary", "");
  f.String("bank", &bank, "bank dir", true);
  f.Int("threads", &threads, "threads");
  EXPECT_EQ(f.Parse({"--bank", "b", "--threads", "many"}).message(),
            "--threads: expected an integer, got 'many'");
  FlagSet g("visa x", "summary", "");
  g.String("bank", &bank, "bank dir", true);
  EXPECT_EQ(g.Parse({}).message(), "--bank is required");
  EXPECT_EQ(g.Parse({"--nope"}).message(), "unknown flag --nope");
  EXPECT_EQ(g.Parse({"stray"}).message(), "unexpected argument 'stray'");
  EXPECT_EQ(g.Parse({"--bank"}).message(), "--bank: missing value");
}

TEST(FlagsTest, HelpShowsFlagsAndExample) {
  std::string bank;
  FlagSet f("visa x", "Does x.", "visa x --bank b");
  f.String("bank", &bank, "bank dir", true);
  ASSERT_TRUE(f.Parse({"--help"}).ok());
  EXPECT_TRUE(f.help_requested());
  std::string u = f.Usage();
  EXPECT_NE(u.find("--bank STR"), std::string::npos);
  EXPECT_NE(u.find("Example:\n  visa x --bank b"), std::string::npos);
}

TEST(FlagsTest, HelpNamesEachOfAFixedListOfPositionals) {
  std::vector<std::string> banks;
  FlagSet f("visa x", "Does x.", "");
  f.Positionals({"A", "B"}, &banks, "the two banks, A then B");
  std::string u = f.Usage();
  EXPECT_EQ(u.rfind("Usage: visa x [flags] A B\n", 0), 0u) << u;
  EXPECT_NE(u.find("\n  A, B: the two banks, A then B\n"), std::string::npos) << u;
  ASSERT_TRUE(f.Parse({"a/", "b/"}).ok());
  EXPECT_EQ(banks, (std::vector<std::string>{"a/", "b/"}));

  std::vector<std::string> keys;
  FlagSet g("visa y", "Does y.", "");
  g.Positional("KEY", &keys, "the audit key");
  u = g.Usage();
  EXPECT_EQ(u.rfind("Usage: visa y [flags] KEY\n", 0), 0u) << u;
  EXPECT_NE(u.find("\n  KEY: the audit key\n"), std::string::npos) << u;
}

// An old name sets the new flag (Given says so) and leaves one warning naming the new name;
// errors name the new flag; the help lists the old names.
TEST(FlagsTest, AnOldNameSetsTheNewFlagWithAWarning) {
  int64_t in_flight = 64;
  std::string bank;
  FlagSet f("visa audit", "Audits.", "");
  f.Int("vlm-max-in-flight", &in_flight, "in flight");
  f.String("bank", &bank, "bank");
  ASSERT_TRUE(f.Parse({"--inflight", "8", "--bank", "b/"}).ok());
  EXPECT_EQ(in_flight, 8);
  EXPECT_TRUE(f.Given("vlm-max-in-flight"));
  ASSERT_EQ(f.warnings().size(), 1u);
  EXPECT_EQ(f.warnings()[0],
            "--inflight is now --vlm-max-in-flight: the old name still works, but give "
            "--vlm-max-in-flight");
  EXPECT_EQ(f.Parse({"--inflight=many"}).message(),
            "--vlm-max-in-flight: expected an integer, got 'many'");
  ASSERT_TRUE(f.Parse({"--vlm-max-in-flight", "4"}).ok());
  EXPECT_TRUE(f.warnings().empty());
  EXPECT_NE(f.Usage().find("  --inflight -> --vlm-max-in-flight\n"), std::string::npos)
      << f.Usage();
  // Another command's old name is not taken, but suggested as this command's name.
  FlagSet g("visa stats", "Stats.", "");
  g.String("bank", &bank, "bank");
  EXPECT_EQ(g.Parse({"--bank-dir", "b/"}).message(),
            "unknown flag --bank-dir (did you mean --bank?)");
  EXPECT_TRUE(g.warnings().empty());
  EXPECT_EQ(g.Usage().find("Old names"), std::string::npos);
}

TEST(FlagsTest, DefaultTextReplacesTheDeclaredValue) {
  double below = -1;
  FlagSet f("visa x", "x", "");
  f.Double("reaudit-below", &below, "policy");
  EXPECT_NE(f.Usage().find("(default -1)"), std::string::npos);
  f.DefaultText("reaudit-below", "off");
  EXPECT_NE(f.Usage().find("policy (default off)"), std::string::npos) << f.Usage();
}

TEST(FlagsTest, SplitListTrimsAndDropsEmptyItems) {
  EXPECT_EQ(SplitList("http://a:8000/v1, http://b:8000/v1"),
            (std::vector<std::string>{"http://a:8000/v1", "http://b:8000/v1"}));
  EXPECT_EQ(SplitList(" a ,,\tb\t,  ,c"), (std::vector<std::string>{"a", "b", "c"}));
  EXPECT_EQ(SplitList("one"), (std::vector<std::string>{"one"}));
  EXPECT_TRUE(SplitList("").empty());
  EXPECT_TRUE(SplitList(" , ,").empty());
}

TEST(ProgressTest, FormatsRateAndEta) {
  EXPECT_EQ(Progress::Format("export", 50, 100, 10, false), "export: 50/100 (50.0%) 10.0/s ETA 5s");
  EXPECT_EQ(Progress::Format("export", 50, 0, 10, false), "export: 50 done 10.0/s");
  std::string tty = Progress::Format("x", 1, 2, 0, true);
  EXPECT_NE(tty.find("[###############...............]"), std::string::npos) << tty;
  EXPECT_NE(tty.find("ETA ?"), std::string::npos);
}

TEST(ProgressTest, FinishedLineShowsTheOverallRateNotAnEta) {
  EXPECT_EQ(Progress::FormatFinished("export", 100, 100, 100, 4, false),
            "export: 100/100 (100.0%) in 4s, 25.0/s");
  // Resumed: 60 were done before; the rate counts this run's 40.
  EXPECT_EQ(Progress::FormatFinished("audit", 100, 100, 40, 8, false),
            "audit: 100/100 (100.0%) in 8s, 5.0/s (40 this run)");
  EXPECT_EQ(Progress::FormatFinished("audit", 48, 48, 0, 0.2, false),
            "audit: 48/48 (100.0%), nothing left to do");
  std::string tty = Progress::FormatFinished("submit", 48, 48, 48, 2, true);
  EXPECT_NE(tty.find("[##############################] 48/48 100.0% in 2s, 24.0/s"),
            std::string::npos)
      << tty;
  EXPECT_EQ(tty.find("ETA"), std::string::npos) << tty;
  EXPECT_EQ(tty.find("0.0/s"), std::string::npos) << tty;
}

}  // namespace
}  // namespace visa::cli

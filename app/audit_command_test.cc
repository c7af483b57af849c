#include "app/audit_command.h"

#include <gtest/gtest.h>

#include <unistd.h>
#include <fstream>

namespace visa::app {
namespace {

// `visa audit`'s configuration from its flags (and a --config file), as RunAudit checks it.
class AuditConfigTest : public ::testing::Test {
 protected:
  StatusOr<config::ServeConfig> ConfigOf(const std::vector<std::string>& argv) {
    flags_ = std::make_unique<cli::FlagSet>("visa audit", "", "");
    f_ = AuditFlags();
    options_ = ConfigFlags();
    flags_->String("config", &f_.config_path, "");
    flags_->Int("max-crops", &f_.max_crops, "");
    options_.Register(flags_.get(), ConfigFlags::kAuditKeys);
    if (Status s = flags_->Parse(argv); !s.ok()) return s;
    return AuditConfigOf(f_, *flags_, options_);
  }
  std::unique_ptr<cli::FlagSet> flags_;
  AuditFlags f_;
  ConfigFlags options_;
};

const std::vector<std::string> kBankAndEndpoint = {"--bank", "/b", "--vlm-endpoints",
                                                   "http://127.0.0.1:1/v1"};

std::vector<std::string> With(std::vector<std::string> more) {
  std::vector<std::string> argv = kBankAndEndpoint;
  argv.insert(argv.end(), more.begin(), more.end());
  return argv;
}

TEST_F(AuditConfigTest, ABankAndAnEndpointAreRequired) {
  EXPECT_EQ(ConfigOf({"--vlm-endpoints", "http://x/v1"}).status().message(),
            "--bank is required (or bank.dir in --config)");
  EXPECT_EQ(ConfigOf({"--bank", "/b"}).status().message(),
            "--vlm-endpoints: no endpoint given (or vlm.endpoints in --config)");
  StatusOr<config::ServeConfig> ok = ConfigOf(kBankAndEndpoint);
  ASSERT_TRUE(ok.ok()) << ok.status().ToString();
  EXPECT_FALSE(ok->reaudit.enabled);
}

// The re-audit flags give storage's policy, and its one check names the flags.
TEST_F(AuditConfigTest, ReauditFlagsGiveThePolicyAndItsCheckNamesTheFlags) {
  StatusOr<config::ServeConfig> on =
      ConfigOf(With({"--reaudit-below", "0.4", "--reaudit-max-views", "3"}));
  ASSERT_TRUE(on.ok()) << on.status().ToString();
  EXPECT_EQ(on->reaudit, (storage::ReauditPolicy{true, 0.4, 3}));
  Status alone = ConfigOf(With({"--reaudit-max-views", "2"})).status();
  EXPECT_EQ(alone.code(), StatusCode::kInvalidArgument);
  EXPECT_NE(alone.message().find("--reaudit-max-views"), std::string::npos) << alone.message();
  EXPECT_NE(alone.message().find("needs reaudit.below_reliability (--reaudit-below)"),
            std::string::npos)
      << alone.message();
  Status high = ConfigOf(With({"--reaudit-below", "1.5"})).status();
  EXPECT_NE(high.message().find("(--reaudit-below): must be a reliability in [0, 1], got 1.5"),
            std::string::npos)
      << high.message();
  Status many =
      ConfigOf(With({"--reaudit-below", "0.5", "--reaudit-max-views", "4294967297"})).status();
  EXPECT_NE(many.message().find("(--reaudit-max-views): must be in [1, 8], got 4294967297"),
            std::string::npos)
      << many.message();
}

TEST_F(AuditConfigTest, TimeoutBudgetAndConfigFileErrorsNameTheFlag) {
  EXPECT_EQ(ConfigOf(With({"--vlm-request-timeout-s", "0"})).status().message(),
            "vlm.request_timeout_s (--vlm-request-timeout-s): must be > 0 seconds");
  EXPECT_EQ(ConfigOf(With({"--max-crops", "-1"})).status().message(),
            "--max-crops must be >= 0 (0 = no budget)");
  // The file is `visa serve`'s: its serving keys are read (and checked) but not used.
  const std::string path =
      ::testing::TempDir() + "/audit_config_" + std::to_string(::getpid()) + ".toml";
  std::ofstream(path) << "[server]\nlisten = \"0.0.0.0:1\"\n[reaudit]\nbelow_reliability = 0.25\n";
  StatusOr<config::ServeConfig> file = ConfigOf(With({"--config", path}));
  ASSERT_TRUE(file.ok()) << file.status().ToString();
  EXPECT_EQ(file->reaudit, (storage::ReauditPolicy{true, 0.25, 8}));
  std::ofstream(path) << "[vlm]\nmax_in_fligth = 3\n";
  EXPECT_EQ(ConfigOf(With({"--config", path}))
                .status()
                .message()
                .rfind("--config: " + path +
                           ":2: vlm.max_in_fligth: "
                           "unknown option",
                       0),
            0u);
  std::remove(path.c_str());
}

TEST(AuditSummaryTest, TextAndJsonSayTheSameFiguresAndTheBudget) {
  AuditSummary s;
  s.shard_index = 3;
  s.shard_count = 16;
  s.ours = 10;
  s.now.done = 4;
  s.now.pending = 6;
  s.committed = 4;
  s.max_crops = 4;
  EXPECT_TRUE(s.budget_reached());
  EXPECT_EQ(AuditSummaryText(s),
            "audit: shard 3/16: 10 crops; done 4, failed 0, pending 6 (this run committed 4)\n"
            "audit: budget reached: this run committed 4 crops (--max-crops 4); 6 remain: rerun "
            "the same command to continue\n");
  const nlohmann::json j = AuditSummaryJson(s);
  EXPECT_EQ(j["shard"], "3/16");
  EXPECT_EQ(j["crops"], 10);
  EXPECT_EQ(j["pending"], 6);
  EXPECT_EQ(j["budget_reached"], true);
  // Interrupted, or nothing left: no budget line.
  s.interrupted = true;
  EXPECT_FALSE(s.budget_reached());
  s.interrupted = false;
  s.now.pending = 0;
  s.now.done = 10;
  s.now.held = 2;
  EXPECT_FALSE(s.budget_reached());
  EXPECT_EQ(AuditSummaryText(s),
            "audit: shard 3/16: 10 crops; done 10, failed 0, pending 0, held 2 (further views "
            "the re-audit policy has not released; --reaudit-below sends them) (this run "
            "committed 4)\n");
}

}  // namespace
}  // namespace visa::app

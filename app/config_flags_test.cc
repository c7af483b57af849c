#include "app/config_flags.h"

#include <gtest/gtest.h>

namespace visa::app {
namespace {

// A flag given overrides the file's value; one not given leaves it; the old name of a shared
// option is taken by `visa audit` (and warns); the serving options are not audit's flags.
TEST(ConfigFlagsTest, GivenFlagsOverrideTheFileAndAuditTakesOnlyItsOptions) {
  ConfigFlags options;
  cli::FlagSet flags("visa audit", "", "");
  options.Register(&flags, ConfigFlags::kAuditKeys);
  ASSERT_TRUE(flags.Parse({"--inflight", "8", "--vlm-endpoints", "http://a/v1, http://b/v1"}).ok());
  EXPECT_EQ(flags.warnings().size(), 1u);
  config::ServeConfig cfg;
  ASSERT_TRUE(config::LoadServeConfigString("[vlm]\nmax_in_flight = 3\nmodel = \"m\"\n"
                                            "[server]\nlisten = \"0.0.0.0:1\"\n",
                                            "visa.toml", &cfg)
                  .ok());
  options.Apply(flags, &cfg);
  EXPECT_EQ(cfg.max_in_flight, 8);
  EXPECT_EQ(cfg.model, "m");
  EXPECT_EQ(cfg.endpoints, (std::vector<std::string>{"http://a/v1", "http://b/v1"}));
  EXPECT_NE(flags.Parse({"--server-listen", "x:1"}).message().find("unknown flag"),
            std::string::npos);
  EXPECT_TRUE(ConfigFlags::AuditTakes("workers.lease_s"));
  EXPECT_FALSE(ConfigFlags::AuditTakes("workers.start_paused"));
  EXPECT_FALSE(ConfigFlags::AuditTakes("bank.read_only"));
  EXPECT_FALSE(ConfigFlags::AuditTakes("auth.allow_unauthenticated"));
}

TEST(ConfigFlagsTest, ANegativeReauditBelowIsRefusedAndMessagesNameTheFlag) {
  ConfigFlags options;
  cli::FlagSet flags("visa serve", "", "");
  options.Register(&flags, ConfigFlags::kAllKeys);
  ASSERT_TRUE(flags.Parse({"--reaudit-below", "-1"}).ok());
  config::ServeConfig cfg;
  options.Apply(flags, &cfg);
  // The flag turns the policy on; the one check of the policy refuses the value, and the
  // message names the flag.
  EXPECT_TRUE(cfg.reaudit.enabled);
  EXPECT_EQ(WithFlagName(config::ValidateWorkConfig(cfg).message())
                .rfind("reaudit.below_reliability (--reaudit-below): must be a reliability in "
                       "[0, 1], got -1",
                       0),
            0u)
      << config::ValidateWorkConfig(cfg).message();
  EXPECT_EQ(WithFlagName("vlm.max_in_flight: 0 is outside [1, 4096]"),
            "vlm.max_in_flight (--vlm-max-in-flight): 0 is outside [1, 4096]");
  EXPECT_EQ(WithFlagName("bank.dir: required"), "bank.dir (--bank): required");
  EXPECT_EQ(WithFlagName("something else"), "something else");
  // Every key the message names gets its flag, whole words only.
  EXPECT_EQ(WithFlagName("reaudit.max_views: needs reaudit.below_reliability; off"),
            "reaudit.max_views (--reaudit-max-views): needs reaudit.below_reliability "
            "(--reaudit-below); off");
  EXPECT_EQ(WithFlagName("limits.max_submit_streams_per_token: >= 1"),
            "limits.max_submit_streams_per_token (--limits-max-submit-streams-per-token): >= 1");
}

}  // namespace
}  // namespace visa::app

#include "app/reaudit_flags.h"

#include <gtest/gtest.h>

#include "core/view_key.h"
#include "server/serve_config.h"

namespace visa::app {
namespace {

std::string ServeHelpOf(const char* key) {
  for (const server::ServeOption& o : server::ServeOptions()) {
    if (std::string_view(key) == o.key) return o.help;
  }
  return "";
}

// The help line of --name in `usage`.
std::string LineOf(const std::string& usage, const std::string& name) {
  const size_t at = usage.find("  --" + name + " ");
  if (at == std::string::npos) return "";
  return usage.substr(at, usage.find('\n', at) - at);
}

TEST(ReauditFlagsTest, AuditAndServeDeclareTheSameFlagsWithTheConfigurationsHelp) {
  double below = 0;
  int64_t max_views = kMaxViews;
  cli::FlagSet audit("visa audit", "", "");
  DeclareReauditFlags(&audit, &below, &max_views, /*with_config_keys=*/false);
  ASSERT_TRUE(audit.Parse({"--reaudit-below", "0.4", "--reaudit-max-views=3"}).ok());
  EXPECT_EQ(below, 0.4);
  EXPECT_EQ(max_views, 3);
  EXPECT_TRUE(audit.Given("reaudit-below"));

  server::ServeConfig cfg;
  cli::FlagSet serve("visa serve", "", "");
  DeclareReauditFlags(&serve, &cfg.reaudit_below, &cfg.reaudit_max_views,
                      /*with_config_keys=*/true);
  ASSERT_TRUE(serve.Parse({"--reaudit-max-views", "2"}).ok());
  EXPECT_EQ(cfg.reaudit_max_views, 2);
  EXPECT_FALSE(serve.Given("reaudit-below"));

  const std::string a = audit.Usage(), s = serve.Usage();
  const std::string below_help = ServeHelpOf("reaudit.below_reliability");
  const std::string views_help = ServeHelpOf("reaudit.max_views");
  ASSERT_FALSE(below_help.empty());
  ASSERT_FALSE(views_help.empty());
  EXPECT_NE(LineOf(a, "reaudit-below").find(below_help + " (default 0)"), std::string::npos) << a;
  EXPECT_NE(LineOf(s, "reaudit-below").find(below_help + " [reaudit.below_reliability]"),
            std::string::npos)
      << s;
  EXPECT_NE(LineOf(a, "reaudit-max-views").find(views_help + " (default 8)"), std::string::npos)
      << a;
  EXPECT_NE(LineOf(s, "reaudit-max-views").find(views_help + " [reaudit.max_views]"),
            std::string::npos)
      << s;
  EXPECT_TRUE(IsReauditOption("reaudit.max_views"));
  EXPECT_FALSE(IsReauditOption("vlm.model"));
}

}  // namespace
}  // namespace visa::app

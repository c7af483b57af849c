#include "app/reaudit_flags.h"

#include <string>
#include <string_view>

#include "server/serve_config.h"

namespace visa::app {
namespace {

constexpr char kBelowKey[] = "reaudit.below_reliability";
constexpr char kMaxViewsKey[] = "reaudit.max_views";

// The option's help in the serve configuration, with its key when asked.
std::string HelpOf(const char* key, bool with_config_keys) {
  std::string help;
  for (const server::ServeOption& o : server::ServeOptions()) {
    if (std::string_view(key) == o.key) help = o.help;
  }
  if (with_config_keys) help += " [" + std::string(key) + "]";
  return help;
}

}  // namespace

void DeclareReauditFlags(cli::FlagSet* flags, double* below, int64_t* max_views,
                         bool with_config_keys) {
  flags->Double(server::FlagNameOf(kBelowKey), below, HelpOf(kBelowKey, with_config_keys));
  flags->Int(server::FlagNameOf(kMaxViewsKey), max_views, HelpOf(kMaxViewsKey, with_config_keys));
}

bool IsReauditOption(std::string_view key) { return key == kBelowKey || key == kMaxViewsKey; }

}  // namespace visa::app

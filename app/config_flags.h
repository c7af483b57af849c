// The flags of the options in `visa serve`'s TOML file (config/serve_config.h), declared from
// its one table for `visa serve` (every option) and `visa audit` (the options of a bank, a
// VLM client, the workers and the re-audit policy): each flag is named FlagNameOf(key), shows
// the option's help with its key in brackets, and its default is ServeConfig's, so the two
// commands and the file say the same thing.
//
//   ConfigFlags options;
//   options.Register(&flags, ConfigFlags::kAuditKeys);
//   if (int rc = flags.ParseOrExit(args); rc >= 0) return rc;
//   config::ServeConfig cfg;                          // defaults, then --config, then:
//   options.Apply(flags, &cfg);                       // the flags given override
//
// Thread safety: not thread safe.
#ifndef VISA_APP_CONFIG_FLAGS_H_
#define VISA_APP_CONFIG_FLAGS_H_

#include <map>
#include <string>
#include <string_view>
#include <vector>

#include "cli/flags.h"
#include "config/serve_config.h"
#include "core/status.h"
#include "vlm/vlm_client.h"

namespace visa::app {

class ConfigFlags {
 public:
  enum Keys { kAllKeys, kAuditKeys };

  // Declares a flag for every option `keys` takes.
  void Register(cli::FlagSet* flags, Keys keys);
  // Copies the options given as flags into *cfg (config::CopyOption: --reaudit-below turns the
  // re-audit policy on). Their values are checked with the file's, by config's checks.
  void Apply(const cli::FlagSet& flags, config::ServeConfig* cfg) const;

  // Whether `visa audit` takes the option (its key); the others are serving's and `visa audit
  // --config` leaves them unread.
  static bool AuditTakes(std::string_view key);

 private:
  config::ServeConfig values_;                // what the flags parse into
  std::map<std::string, std::string> lists_;  // list options' flags, by key
  std::vector<const config::ServeOption*> registered_;
};

// "vlm.max_in_flight: 0 is outside [1, 4096]" -> "vlm.max_in_flight (--vlm-max-in-flight): ...":
// every option key a message names (a whole word) is followed by its flag.
std::string WithFlagName(const std::string& message);

// The VLM client the options describe (endpoints, in flight, timeouts, attempts, key, schema).
vlm::VlmClientOptions VlmOptionsOf(const config::ServeConfig& c);

}  // namespace visa::app

#endif  // VISA_APP_CONFIG_FLAGS_H_

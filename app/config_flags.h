// The flags of the options in `visa serve`'s TOML file (server/serve_config.h), declared from
// its one table for `visa serve` (every option) and `visa audit` (the options of a bank, a
// VLM client, the workers and the re-audit policy): each flag is named FlagNameOf(key), shows
// the option's help with its key in brackets, and its default is ServeConfig's, so the two
// commands and the file say the same thing.
//
//   ConfigFlags options;
//   options.Register(&flags, ConfigFlags::kAuditKeys);
//   if (int rc = flags.ParseOrExit(args); rc >= 0) return rc;
//   server::ServeConfig cfg;                          // defaults, then --config, then:
//   VISA_RETURN_IF_ERROR(options.Apply(flags, &cfg));  // the flags given override
//
// Thread safety: not thread safe.
#ifndef VISA_APP_CONFIG_FLAGS_H_
#define VISA_APP_CONFIG_FLAGS_H_

#include <map>
#include <string>
#include <string_view>
#include <vector>

#include "cli/flags.h"
#include "core/status.h"
#include "server/serve_config.h"
#include "vlm/vlm_client.h"

namespace visa::app {

class ConfigFlags {
 public:
  enum Keys { kAllKeys, kAuditKeys };

  // Declares a flag for every option `keys` takes.
  void Register(cli::FlagSet* flags, Keys keys);
  // Copies the options given as flags into *cfg. INVALID_ARGUMENT for --reaudit-below below 0
  // (below 0 is the file's "not given").
  Status Apply(const cli::FlagSet& flags, server::ServeConfig* cfg) const;

  // Whether `visa audit` takes the option (its key); the others are serving's and `visa audit
  // --config` leaves them unread.
  static bool AuditTakes(std::string_view key);

 private:
  server::ServeConfig values_;                // what the flags parse into
  std::map<std::string, std::string> lists_;  // list options' flags, by key
  std::vector<const server::ServeOption*> registered_;
};

// "vlm.max_in_flight: 0 is outside [1, 4096]" -> "vlm.max_in_flight (--vlm-max-in-flight): ...":
// a message that begins with an option's key also names its flag.
std::string WithFlagName(const std::string& message);

// The VLM client the options describe (endpoints, in flight, timeouts, attempts, key, schema).
vlm::VlmClientOptions VlmOptionsOf(const server::ServeConfig& c);

}  // namespace visa::app

#endif  // VISA_APP_CONFIG_FLAGS_H_

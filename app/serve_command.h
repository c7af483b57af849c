#ifndef VISA_APP_SERVE_COMMAND_H_
#define VISA_APP_SERVE_COMMAND_H_

#include "cli/command.h"

namespace visa::app {

// `visa serve`: the audit server. Options from --config FILE (TOML) and flags (a flag overrides
// the file); see docs/service.md. Runs until SIGTERM or Ctrl-C, then drains: no new leases,
// work in flight finished or released within workers.drain_s, then the gRPC server stops.
// Exit 0 after a clean drain, 1 when it cannot start (the message names the option), 2 on a
// usage error.
int RunServe(const cli::Args& args);

}  // namespace visa::app

#endif  // VISA_APP_SERVE_COMMAND_H_

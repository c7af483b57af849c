// The `visa` subcommand interface. Each subcommand is a function taking the arguments after its
// name and returning the process exit status: 0 ok, 1 failure, 2 usage error, and
// kExitInterrupted (130, the shell's 128 + SIGINT) when Ctrl-C or SIGTERM stopped it at a safe
// point: what was done is kept and rerunning the same command resumes. The commands live in
// app/ (one file per subcommand or group, over the components' libraries); app/main.cc lists
// them.
#ifndef VISA_CLI_COMMAND_H_
#define VISA_CLI_COMMAND_H_

#include <string>
#include <vector>

namespace visa::cli {

using Args = std::vector<std::string>;

// Stopped by Ctrl-C or SIGTERM; rerun the same command to resume (cli/interrupt.h).
inline constexpr int kExitInterrupted = 130;

struct Command {
  const char* name;
  const char* summary;  // one line for `visa --help`
  int (*run)(const Args& args);
};

}  // namespace visa::cli

#endif  // VISA_CLI_COMMAND_H_

// The flags that were renamed so that one setting has one name in every `visa` command: the
// name of its key in `visa serve`'s TOML file (config/serve_config.h; "vlm.max_in_flight" is
// --vlm-max-in-flight), except the bank directory, which is --bank everywhere. An old name
// still works in the command that had it, with a warning on stderr naming the new one; in any
// other command "did you mean" suggests the new name (`visa stats --bank-dir` -> --bank).
//
//   for (const FlagRename& r : FlagRenames()) ...   // what tests/flag_names_e2e_test.cc runs
//
// FlagSet (cli/flags.h) reads the table by its command name ("visa audit"). README.md's
// command-line section lists the same mapping. Thread safety: the table is immutable.
#ifndef VISA_CLI_FLAG_RENAMES_H_
#define VISA_CLI_FLAG_RENAMES_H_

#include <vector>

namespace visa::cli {

struct FlagRename {
  const char* command;   // "visa audit": the FlagSet's command name
  const char* old_name;  // without the dashes: "inflight"
  const char* new_name;  // "vlm-max-in-flight"
};

const std::vector<FlagRename>& FlagRenames();

}  // namespace visa::cli

#endif  // VISA_CLI_FLAG_RENAMES_H_

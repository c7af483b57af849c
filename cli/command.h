// The `visa` subcommand interface. Each subcommand is a function taking the arguments after its
// name and returning the process exit status (0 ok, 1 failure, 2 usage error). Its code lives
// with the component it drives (storage/, server/, client/, trainer/); app/main.cc lists them.
#ifndef VISA_CLI_COMMAND_H_
#define VISA_CLI_COMMAND_H_

#include <string>
#include <vector>

namespace visa::cli {

using Args = std::vector<std::string>;

struct Command {
  const char* name;
  const char* summary;  // one line for `visa --help`
  int (*run)(const Args& args);
};

}  // namespace visa::cli

#endif  // VISA_CLI_COMMAND_H_

#ifndef VISA_APP_VERSION_COMMAND_H_
#define VISA_APP_VERSION_COMMAND_H_

#include <string>

#include "cli/command.h"

namespace visa::app {

// `visa version`: the version, git revision and the versions of the libraries linked.
int RunVersion(const cli::Args& args);
// The text `visa version` prints.
std::string VersionText();

}  // namespace visa::app

#endif  // VISA_APP_VERSION_COMMAND_H_

#include "app/version_command.h"

#include <iostream>

#include "cli/flags.h"
#include "server/version_info.h"

namespace visa::app {

std::string VersionText() { return server::VersionText(server::BuildVersionInfo()); }

int RunVersion(const cli::Args& args) {
  cli::FlagSet flags("visa version", "Prints the version, the git revision and library versions.",
                "visa version");
  if (int rc = flags.ParseOrExit(args); rc >= 0) return rc;
  std::cout << VersionText();
  return 0;
}

}  // namespace visa::app

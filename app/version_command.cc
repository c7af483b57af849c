#include "app/version_command.h"

#include <iostream>

#include "app/message_json.h"
#include "cli/flags.h"
#include "server/version_info.h"

namespace visa::app {

std::string VersionText() { return server::VersionText(server::BuildVersionInfo()); }

int RunVersion(const cli::Args& args) {
  cli::FlagSet flags("visa version", "Prints the version, the git revision and library versions.",
                     "visa version");
  bool json = false;
  flags.Bool("json", &json, "print JSON for scripts (GetVersion's fields) instead of text");
  if (int rc = flags.ParseOrExit(args); rc >= 0) return rc;
  if (json) {
    std::cout << MessageToJson(server::BuildVersionInfo()).dump(2) << "\n";
    return 0;
  }
  std::cout << VersionText();
  return 0;
}

}  // namespace visa::app

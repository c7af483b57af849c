// `visa stats`, `visa get` and `visa gallery`: looking at a bank. Each opens the bank
// read-only, so they are safe to run while a server or `visa audit` writes it.
#ifndef VISA_APP_INSPECT_COMMANDS_H_
#define VISA_APP_INSPECT_COMMANDS_H_

#include "cli/command.h"

namespace visa::app {

int RunStats(const cli::Args& args);
int RunGet(const cli::Args& args);
int RunGallery(const cli::Args& args);

}  // namespace visa::app

#endif  // VISA_APP_INSPECT_COMMANDS_H_

#ifndef VISA_APP_PROGRESS_COMMAND_H_
#define VISA_APP_PROGRESS_COMMAND_H_

#include <string>

#include "cli/command.h"
#include "client/audit_client.h"  // v1::Progress, as the client returns it

namespace visa::app {

// `visa progress --server ADDR`: a live bar of the server's queue (done + failed of all crops,
// rate, ETA) until nothing is pending or leased (or Ctrl-C); --once prints the figures once.
int RunProgress(const cli::Args& args);

// One line of figures, for --once and the final line.
std::string FormatProgress(const v1::Progress& p);

}  // namespace visa::app

#endif  // VISA_APP_PROGRESS_COMMAND_H_

// The trainer's `visa` subcommands (registered in app/main.cc):
//   visa loss --in FRAME.json       one frame's VISA losses and gradient as JSON
//   visa eval --pred DIR --gt DIR --protocol NAME   occupancy metrics (per frame, --rollout,
//                                                   --forecast)
//   visa report RUN.json...          runs of `visa eval --json` -> mean +- std tables
// Each returns the process exit status: 0 ok, 1 failure (message names the file), 2 usage.
#ifndef VISA_APP_TRAINER_COMMANDS_H_
#define VISA_APP_TRAINER_COMMANDS_H_

#include "cli/command.h"

namespace visa::app {

int RunLoss(const cli::Args& args);
int RunEval(const cli::Args& args);
int RunReport(const cli::Args& args);

}  // namespace visa::app

#endif  // VISA_APP_TRAINER_COMMANDS_H_

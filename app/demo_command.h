// `visa demo`: the whole job end to end on generated data, on this machine, in a few minutes.
// It generates a small synthetic nuScenes dataset, extracts the crops, starts the VLM
// simulator (the only simulated part: an OpenAI-compatible server on loopback that sees only
// the crop) and a real audit server with bearer tokens, submits the crops over gRPC, waits
// with a progress bar, stops the server (SIGTERM drains), prints the paper's diagnostic
// tables, writes the gallery, and says where everything is. Rerunning it resumes: each step
// reuses what the previous run finished.
#ifndef VISA_APP_DEMO_COMMAND_H_
#define VISA_APP_DEMO_COMMAND_H_

#include "cli/command.h"

namespace visa::app {

int RunDemo(const cli::Args& args);

}  // namespace visa::app

#endif  // VISA_APP_DEMO_COMMAND_H_

#ifndef VISA_APP_SUBMIT_COMMAND_H_
#define VISA_APP_SUBMIT_COMMAND_H_

#include "cli/command.h"

namespace visa::app {

// `visa submit --server ADDR --manifest FILE`: streams the crops of a manifest (JSONL of
// CropRecord; image_path relative to the manifest's directory) to the audit server, with a
// progress bar. Resumable: crops the server already knows are counted "already known" and
// change nothing, so rerunning after Ctrl-C or a failure continues where it stopped.
// The manifest is read as `visa audit` reads it (extract/manifest.h): a bad line is reported
// (file:line) and skipped, a torn last line is dropped with a warning.
// Exit 0 when every crop is accepted or known, 1 when any line or crop was bad (each named by
// file:line), 2 on a usage error, cli::kExitInterrupted (130) when interrupted.
int RunSubmit(const cli::Args& args);

}  // namespace visa::app

#endif  // VISA_APP_SUBMIT_COMMAND_H_

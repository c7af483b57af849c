// Ctrl-C and SIGTERM handling for long commands: the first signal asks the command to stop at
// the next safe point (work done so far stays committed, a rerun resumes); a second one exits
// at once with status kExitInterrupted (130, cli/command.h).
//
//   InstallInterruptHandlers();
//   while (!InterruptRequested()) { ...one committed batch... }
//
// Libraries never see this flag: a command hands them a cli::Progress (cli/progress_bar.h),
// the core/job_control.h whose StopRequested is InterruptRequested.
// Thread safety: InterruptRequested may be called from any thread (and the signal handler).
#ifndef VISA_CLI_INTERRUPT_H_
#define VISA_CLI_INTERRUPT_H_

namespace visa::cli {

void InstallInterruptHandlers();
bool InterruptRequested();
// For tests and for commands that stop themselves.
void RequestInterrupt();

}  // namespace visa::cli

#endif  // VISA_CLI_INTERRUPT_H_

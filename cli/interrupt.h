// Ctrl-C and SIGTERM handling for long commands: the first signal asks the command to stop at
// the next safe point (work done so far stays committed, a rerun resumes); a second one exits
// at once with status kExitInterrupted (130, cli/command.h).
//
//   InstallInterruptHandlers();
//   while (!InterruptRequested()) { ...one committed batch... }
//
// Thread safety: InterruptRequested may be called from any thread.
#ifndef VISA_CLI_INTERRUPT_H_
#define VISA_CLI_INTERRUPT_H_

namespace visa::cli {

void InstallInterruptHandlers();
bool InterruptRequested();
// For tests and for commands that stop themselves.
void RequestInterrupt();

}  // namespace visa::cli

#endif  // VISA_CLI_INTERRUPT_H_

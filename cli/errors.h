// The one shape of a command's lines on stderr, so that every command says what went wrong,
// what to watch and what it did the same way: "<command>: <message>", a warning with
// "warning: " before its message.
//   visa eval: --gt data/gts: not a directory                                   Fail, Error
//   visa import: --batch: must be in [1, 1000000] (see 'visa import --help')    FailUsage
//   visa extract: interrupted; rerun the same command to resume                 Interrupted
//   visa eval: warning: 3 of 40 frames name no sample of v1.0-mini; left out    Warn
//   visa import: 500 records: 500 new, 0 replaced an older or invalid audit     Note
//
//   if (!s.ok()) return cli::Fail("visa eval", s);                    // prints; returns 1
//   return cli::Fail("visa eval", "give --rollout or --forecast", cli::kExitUsage);  // 2
//   if (!r.ok()) return cli::FailRun("visa merge", r.status());  // 130 when it was stopped
//   if (stats.interrupted) return cli::Interrupted("visa extract");  // 130
//   cli::Error("visa check", problem);  // one of several; the command fails at its end
//   cli::Warn("visa eval", "3 of 40 frames name no sample");
//   cli::Note("visa export", "500 audits written to out.jsonl");
//
// The message is printed as given (a Status's message, without its code; a caller that wants
// the code passes s.ToString()). A command's data goes to stdout; only its own report, these
// lines and progress go to stderr. Thread safety: each line is one write to std::cerr.
#ifndef VISA_CLI_ERRORS_H_
#define VISA_CLI_ERRORS_H_

#include <string_view>

#include "cli/command.h"
#include "core/status.h"

namespace visa::cli {

inline constexpr int kExitFailure = 1;
inline constexpr int kExitUsage = 2;

// Prints the error "<command>: <message>" and returns `exit_code`.
int Fail(std::string_view command, std::string_view message, int exit_code = kExitFailure);
int Fail(std::string_view command, const Status& s, int exit_code = kExitFailure);
// A usage error: prints "<command>: <message> (see '<command> --help')", returns kExitUsage.
int FailUsage(std::string_view command, std::string_view message);
// A run that ended with the error `s`: prints it as Fail does and returns kExitInterrupted when
// `s` is kCancelled (a stop request was honoured: rerunning resumes), kExitFailure otherwise.
int FailRun(std::string_view command, const Status& s);
// Prints "<command>: interrupted; rerun the same command to resume", returns kExitInterrupted.
int Interrupted(std::string_view command);
// Prints the error "<command>: <message>" of a command that goes on (it fails at its end).
void Error(std::string_view command, std::string_view message);
// Prints "<command>: warning: <message>": something left out or suspect; the command succeeds.
void Warn(std::string_view command, std::string_view message);
// Prints "<command>: <message>": a line of the command's own report (what it did), on stderr
// so that stdout keeps the data.
void Note(std::string_view command, std::string_view message);

}  // namespace visa::cli

#endif  // VISA_CLI_ERRORS_H_

// The one shape of a command's error and warning lines on stderr, so that every command says
// what went wrong the same way:
//   visa eval: --gt data/gts: not a directory
//   visa eval: warning: 3 of 40 frames name no sample of v1.0-mini; left out of the rollout
//
//   if (!s.ok()) return cli::Fail("visa eval", s);                    // prints; returns 1
//   return cli::Fail("visa eval", "give --rollout or --forecast", cli::kExitUsage);  // 2
//   cli::Warn("visa eval", "3 of 40 frames name no sample");
//
// The message is printed as given (a Status's message, without its code). Thread safety: each
// line is one write to std::cerr.
#ifndef VISA_CLI_ERRORS_H_
#define VISA_CLI_ERRORS_H_

#include <string_view>

#include "core/status.h"

namespace visa::cli {

inline constexpr int kExitFailure = 1;
inline constexpr int kExitUsage = 2;

// Prints "<command>: <message>" and returns `exit_code`.
int Fail(std::string_view command, std::string_view message, int exit_code = kExitFailure);
int Fail(std::string_view command, const Status& s, int exit_code = kExitFailure);
// Prints "<command>: warning: <message>".
void Warn(std::string_view command, std::string_view message);

}  // namespace visa::cli

#endif  // VISA_CLI_ERRORS_H_

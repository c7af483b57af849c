#include "cli/errors.h"

#include <iostream>
#include <string>

namespace visa::cli {
namespace {

// One write, so that lines of several threads do not interleave.
void PrintLine(std::string_view command, std::string_view kind, std::string_view message) {
  std::string line(command);
  line += ": ";
  line += kind;
  line += message;
  line += "\n";
  std::cerr << line << std::flush;
}

}  // namespace

int Fail(std::string_view command, std::string_view message, int exit_code) {
  PrintLine(command, "", message);
  return exit_code;
}

int Fail(std::string_view command, const Status& s, int exit_code) {
  return Fail(command, s.message(), exit_code);
}

int FailUsage(std::string_view command, std::string_view message) {
  std::string m(message);
  m += " (see '";
  m += command;
  m += " --help')";
  return Fail(command, m, kExitUsage);
}

int FailRun(std::string_view command, const Status& s) {
  return Fail(command, s, s.code() == StatusCode::kCancelled ? kExitInterrupted : kExitFailure);
}

int Interrupted(std::string_view command) {
  return Fail(command, "interrupted; rerun the same command to resume", kExitInterrupted);
}

void Error(std::string_view command, std::string_view message) { PrintLine(command, "", message); }

void Warn(std::string_view command, std::string_view message) {
  PrintLine(command, "warning: ", message);
}

void Note(std::string_view command, std::string_view message) { PrintLine(command, "", message); }

}  // namespace visa::cli

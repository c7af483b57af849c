#include "cli/errors.h"

#include <iostream>
#include <string>

namespace visa::cli {

int Fail(std::string_view command, std::string_view message, int exit_code) {
  std::string line(command);
  line += ": ";
  line += message;
  line += "\n";
  std::cerr << line << std::flush;
  return exit_code;
}

int Fail(std::string_view command, const Status& s, int exit_code) {
  return Fail(command, s.message(), exit_code);
}

void Warn(std::string_view command, std::string_view message) {
  std::string line(command);
  line += ": warning: ";
  line += message;
  line += "\n";
  std::cerr << line << std::flush;
}

}  // namespace visa::cli

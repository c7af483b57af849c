// `visa compare BANK_A BANK_B`: two audit banks of the same crops made by different teachers,
// compared key by key (report/compare.h): the teachers, the keys in both or in one, class
// agreement between them, each one's agreement with the annotation and its reliability
// calibration, attribute agreement, and the crops where they disagree (an HTML gallery of them
// with --gallery). Opens both banks read-only, so it is safe beside a running server.
// Returns 0, 1 on failure (including no key in both banks), 2 for a usage error.
#ifndef VISA_APP_COMPARE_COMMAND_H_
#define VISA_APP_COMPARE_COMMAND_H_

#include "cli/command.h"

namespace visa::app {

int RunCompare(const cli::Args& args);

}  // namespace visa::app

#endif  // VISA_APP_COMPARE_COMMAND_H_

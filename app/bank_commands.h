// The bank's `visa` subcommands: export, import, merge and check (registered in app/main.cc).
//
//   visa export --bank bank/ --out audits.jsonl
//   visa import --bank bank/ --in audits.jsonl --bank-shards 16
//   visa merge --out merged/ --bank-shards 16 run-0/ run-1/ run-2/
//   visa merge --salvage --out saved/ --bank-shards 16 damaged/   (leaves out its bad shards)
//   visa check --bank bank/                                  (integrity_check of every shard)
//
// Each shows a progress bar (plain lines when stderr is not a terminal), stops at a safe point
// on Ctrl-C (exit cli::kExitInterrupted, 130; import and merge keep what was committed and resume
// when rerun; export leaves no partial file), and exits 0 on success, 1 on failure, 2 on a usage
// error, with a message naming the flag or file at fault.
#ifndef VISA_APP_BANK_COMMANDS_H_
#define VISA_APP_BANK_COMMANDS_H_

#include "cli/command.h"

namespace visa::app {

int RunExport(const cli::Args& args);
int RunImport(const cli::Args& args);
int RunMerge(const cli::Args& args);
int RunCheck(const cli::Args& args);

}  // namespace visa::app

#endif  // VISA_APP_BANK_COMMANDS_H_

// The `visa` command line: dispatches to the subcommands listed below.
#include <cstring>
#include <iostream>
#include <string>
#include <vector>

#include "app/audit_command.h"
#include "app/bank_commands.h"
#include "app/canonicalize_command.h"
#include "app/compare_command.h"
#include "app/demo_command.h"
#include "app/extract_command.h"
#include "app/inspect_commands.h"
#include "app/progress_command.h"
#include "app/serve_command.h"
#include "app/submit_command.h"
#include "app/track_command.h"
#include "app/trainer_commands.h"
#include "app/version_command.h"
#include "cli/command.h"
#include "cli/errors.h"
#include "core/suggest.h"

namespace {

using visa::cli::Command;

// One line per subcommand, in the order `visa --help` shows them.
const Command kCommands[] = {
    {"demo", "the whole job end to end on generated data, in a few minutes", visa::app::RunDemo},
    {"stats", "the paper's diagnostic tables for a bank", visa::app::RunStats},
    {"get", "one audit, readable", visa::app::RunGet},
    {"gallery", "a static HTML page of crops and what the teacher said", visa::app::RunGallery},
    {"compare", "compare two teachers' banks of the same crops (agreement, calibration)",
     visa::app::RunCompare},
    {"export", "write a bank's audits as JSONL (key order)", visa::app::RunExport},
    {"import", "add the audits of a JSONL export to a bank", visa::app::RunImport},
    {"merge", "merge banks (any shard counts) into one", visa::app::RunMerge},
    {"check", "check every shard file of a bank (integrity_check)", visa::app::RunCheck},
    {"version", "print the version, git revision and library versions", visa::app::RunVersion},
    {"loss", "one frame's VISA losses and gradient as JSON (debugging)", visa::app::RunLoss},
    {"eval", "occupancy metrics of predictions vs ground truth (paper table)", visa::app::RunEval},
    {"report", "runs of `visa eval --json` into the paper's mean +- std tables",
     visa::app::RunReport},
    {"canonicalize", "canonicalize raw VLM answers from stdin into audits (JSON)",
     visa::app::RunCanonicalize},
    {"audit", "audit a manifest in one process (batch clusters; --shard i/N)", visa::app::RunAudit},
    {"serve", "run the audit server (queue, VLM workers, gRPC queries)", visa::app::RunServe},
    {"submit", "stream a manifest's crops to the audit server", visa::app::RunSubmit},
    {"progress", "show the audit server's progress as a live bar", visa::app::RunProgress},
    {"extract", "nuScenes split -> one JPEG crop per object + crop manifest (JSONL)",
     visa::app::RunExtract},
    {"track", "a detector's nuScenes detections -> tracks (CenterPoint's tracker)",
     visa::app::RunTrack},
};

void PrintHelp(std::ostream& o) {
  o << "visa: the VISA audit service (blind VLM audits of nuScenes objects for occupancy "
       "training)\n\n"
       "Usage: visa <command> [flags]    (visa help <command> or visa <command> --help: its "
       "flags)\n\nCommands:\n";
  for (const Command& c : kCommands) {
    std::string name = c.name;
    o << "  " << name << std::string(name.size() < 14 ? 14 - name.size() : 1, ' ') << c.summary
      << "\n";
  }
  o << "\nExample:\n  visa version\n";
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2) {
    PrintHelp(std::cerr);
    return 2;
  }
  std::string cmd = argv[1];
  std::vector<std::string> args(argv + 2, argv + argc);
  if (cmd == "--help" || cmd == "-h" || cmd == "help") {
    if (cmd != "help" || args.empty()) {
      PrintHelp(std::cout);
      return 0;
    }
    cmd = args[0];  // `visa help CMD`: CMD's own help
    args = {"--help"};
  }
  if (cmd == "--version") cmd = "version";
  std::vector<std::string> names;
  for (const Command& c : kCommands) {
    if (cmd == c.name) return c.run(args);
    names.emplace_back(c.name);
  }
  return visa::cli::FailUsage("visa",
                              "unknown command '" + cmd + "'" + visa::DidYouMean(cmd, names));
}

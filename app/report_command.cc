#include <filesystem>
#include <fstream>
#include <iostream>
#include <nlohmann/json.hpp>

#include "app/trainer_commands.h"
#include "cli/errors.h"
#include "cli/flags.h"
#include "report/run_report.h"

namespace visa::app {

int RunReport(const cli::Args& args) {
  cli::FlagSet flags(
      "visa report",
      "Turns runs of `visa eval --json` (one file per run, each carrying its --method and --run)\n"
      "into the paper's tables: one row per method with the mean +- sample standard deviation\n"
      "over its runs of IoU, mIoU, object mIoU, rare mIoU and near-field object mIoU, and the\n"
      "difference of each mean from the baseline row; per-class IoU (mean over runs) as a second\n"
      "table; the rollout horizons as a third when every run has them. All runs must share one\n"
      "protocol and spec. --format latex writes tabular bodies for \\input in a paper.",
      "visa report runs/*.json --baseline OccWorld --format md\n"
      "  visa report runs/occworld_*.json runs/occworld_visa_*.json --format latex --out "
      "tables.tex");
  std::vector<std::string> files;
  std::string baseline, format_name = "md", out;
  flags.Positional("RUN.json", &files, "outputs of `visa eval --json`, one per run");
  flags.String("baseline", &baseline,
               "the method the differences are taken from (default: the "
               "first method read)");
  flags.String("format", &format_name, "md, latex or csv");
  flags.String("out", &out, "write to this file instead of standard output");
  if (int rc = flags.ParseOrExit(args); rc >= 0) return rc;
  std::optional<report::ReportFormat> format = report::ReportFormatFromName(format_name);
  if (!format) {
    return cli::Fail("visa report",
                     "--format: expected md, latex or csv, got '" + format_name + "'",
                     cli::kExitUsage);
  }
  if (files.empty()) {
    return cli::Fail("visa report",
                     "no run files given; pass the --json outputs of `visa eval`, e.g. visa "
                     "report runs/*.json",
                     cli::kExitUsage);
  }
  std::vector<report::RunFigures> runs;
  for (const std::string& f : files) {
    std::ifstream in(f);
    if (!in) return cli::Fail("visa report", f + ": cannot open (does it exist?)");
    nlohmann::json j = nlohmann::json::parse(in, nullptr, /*allow_exceptions=*/false);
    if (j.is_discarded()) {
      return cli::Fail("visa report", f + ": not JSON (expected the output of `visa eval --json`)");
    }
    StatusOr<report::RunFigures> r = report::RunFromJson(j, f);
    if (!r.ok()) return cli::Fail("visa report", r.status());
    runs.push_back(std::move(r).value());
  }
  StatusOr<report::Report> rep = report::BuildReport(runs, baseline);
  if (!rep.ok()) return cli::Fail("visa report", rep.status());
  const std::string text = report::FormatReport(*rep, *format);
  if (out.empty()) {
    std::cout << text;
    return 0;
  }
  std::ofstream o(out, std::ios::trunc);
  o << text;
  if (!o) {
    return cli::Fail("visa report", "--out " + out + ": cannot write (does its directory exist?)");
  }
  cli::Note("visa report", std::to_string(rep->rows.size()) + " methods, " +
                               std::to_string(runs.size()) + " runs -> " + out);
  return 0;
}

}  // namespace visa::app

// Several runs of `visa eval --json` turned into the paper's tables: one row per method with the
// mean and standard deviation over its runs (seeds) of IoU, mIoU, object mIoU, rare mIoU and
// near-field object mIoU, and each mean's difference from the baseline row; per-class IoU (mean
// over the runs) as a second table; the rollout horizons as a third when the runs have them, and
// for forecast runs (`visa eval --forecast`, which have no per-frame table) the forecast horizons
// with OccWorld's summary row (the mean of 1 s, 2 s and 3 s).
//
//   std::vector<RunFigures> runs;                      // one per file
//   runs.push_back(*RunFromJson(json, "runs/occworld_1.json"));
//   StatusOr<Report> r = BuildReport(runs, "OccWorld");  // "" = the first method read
//   std::cout << FormatReport(*r, ReportFormat::kMarkdown);
//
// The standard deviation is the sample one (n - 1 in the denominator, as numpy's std(ddof=1)
// and torch.std), so three seeds give the spread a paper reports; a method with one run has no
// deviation ("-"). Methods keep the order in which they are first read. A metric that is null
// in a run (undefined: no voxel of that class anywhere) is left out of that metric's mean, and
// the count of runs behind each figure is then shown.
//
// Errors (INVALID_ARGUMENT, naming the file): a file that is not `visa eval --json` output;
// runs evaluated under different protocols or specs (classes, mask, absent rule), which cannot
// share a table; forecast runs mixed with per-frame runs; a file of an older `visa eval` whose
// protocol "surroundocc" meant GaussianFormer's metric (now "gaussianformer"); the same
// (method, run) twice; a --baseline that names no method.
// Thread safety: pure functions.
#ifndef VISA_REPORT_RUN_REPORT_H_
#define VISA_REPORT_RUN_REPORT_H_

#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "core/status.h"

namespace visa::report {

// The headline metrics, in table order.
inline constexpr int kNumHeadline = 5;
inline constexpr const char* kHeadlineNames[kNumHeadline] = {"IoU", "mIoU", "object mIoU",
                                                             "rare mIoU", "near object mIoU"};

struct RunMetrics {
  double headline[kNumHeadline];  // NaN when null
  std::vector<double> class_iou;  // per class of the spec, NaN when null
};

struct RunFigures {
  std::string file, method, run, protocol;
  nlohmann::json spec;
  std::vector<std::string> classes;  // class names, in the spec's order
  bool has_all = true;               // false for a forecast run (its "all" is null)
  RunMetrics all;
  std::vector<int> horizons;        // rollout, ascending
  std::vector<RunMetrics> rollout;  // per horizon (its headline[4] is the near object mIoU)
  std::vector<int> forecast_horizons;
  std::vector<RunMetrics> forecast;  // per forecast horizon; NaN where it had 0 frames
  double summary[4];                 // OccWorld's mean of 1, 2, 3 s (IoU, mIoU, object, rare)
  bool has_summary = false;
};

StatusOr<RunFigures> RunFromJson(const nlohmann::json& j, const std::string& file);

// Mean and sample standard deviation over the runs where the figure is defined.
struct Stat {
  double mean = 0, std = 0;  // NaN when no run defines it; std NaN with fewer than 2
  int n = 0;
};

struct MethodRow {
  std::string method;
  std::vector<std::string> runs;
  Stat headline[kNumHeadline];
  double delta[kNumHeadline];  // mean minus the baseline's mean; NaN for the baseline itself
  std::vector<Stat> class_iou;
  std::vector<std::vector<Stat>> rollout;   // [horizon][headline]
  std::vector<std::vector<Stat>> forecast;  // [forecast horizon][headline]
  Stat summary[4];                          // over the runs that have OccWorld's summary
};

struct Report {
  std::string protocol, spec_text, baseline;  // spec_text: the spec as JSON, to compare runs
  std::string spec_words;  // the spec as the captions say it: "classes car, bus; mask camera"
  std::vector<std::string> classes;
  std::vector<int> horizons;           // those every run has
  std::vector<int> forecast_horizons;  // those every run has
  bool has_all = true;                 // per-frame runs (main and per-class tables)
  std::vector<MethodRow> rows;
};

// `baseline` empty: the first method read.
StatusOr<Report> BuildReport(const std::vector<RunFigures>& runs, const std::string& baseline);

enum class ReportFormat { kMarkdown, kLatex, kCsv };
std::optional<ReportFormat> ReportFormatFromName(const std::string& name);  // md, latex, csv

// Markdown: three GitHub tables with headings. LaTeX: a tabular per table (with \hline only, no
// package needed), method names escaped, ready for \input inside a table environment. CSV: one
// line per figure: table,method,metric,runs,mean,std,delta.
std::string FormatReport(const Report& r, ReportFormat format);

}  // namespace visa::report

#endif  // VISA_REPORT_RUN_REPORT_H_

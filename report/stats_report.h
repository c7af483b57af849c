// The report of `visa stats`: the paper's diagnostic tables (core/bank_stats.h) plus the
// generation cost (crops/s, wall time, tokens, bank size), as aligned text or as JSON.
//
//   StatsReport r;  r.stats = bank.Stats().value();  ...
//   std::cout << FormatStatsReport(r);          // for people
//   std::cout << StatsReportToJson(r).dump(2);  // for scripts
//
// Thread safety: pure functions of plain values.
#ifndef VISA_REPORT_STATS_REPORT_H_
#define VISA_REPORT_STATS_REPORT_H_

#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "core/bank_stats.h"
#include "core/status.h"
#include "storage/bank.h"

namespace visa::report {

struct GenerationCost {
  int64_t runs = 0;
  double wall_s = 0;          // sum over finished runs of (end - start)
  int64_t committed = 0;      // audits committed by those runs
  double crops_per_s = 0;     // committed / wall_s
  int64_t prompt_tokens = 0;  // over every stored audit
  int64_t completion_tokens = 0;
  double mean_latency_ms = 0;  // over audits with a latency
  int64_t bank_bytes = 0;
  int64_t audits = 0;
  // Stored records that do not decode (left out of the tokens and latency; `visa check` names
  // every one), and the first kUnreadableKeysKept of their keys.
  int64_t unreadable_records = 0;
  std::vector<std::string> unreadable_keys;
};

inline constexpr size_t kUnreadableKeysKept = 20;

struct StatsReport {
  BankStats stats;
  GenerationCost cost;
};

// Reads everything a report needs from an open bank (one pass over the audits for tokens). A
// record that does not decode is counted in cost.unreadable_records, not an error.
StatusOr<StatsReport> BuildStatsReport(const storage::Bank& bank);
GenerationCost CostFromRuns(const std::vector<storage::RunInfo>& runs);

// `with_cost` false: the generation-cost section is left out (not known over --server).
std::string FormatStatsReport(const StatsReport& r, bool with_cost = true);
nlohmann::json StatsReportToJson(const StatsReport& r);

}  // namespace visa::report

#endif  // VISA_REPORT_STATS_REPORT_H_

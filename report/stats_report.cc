#include "report/stats_report.h"

#include <cstdio>

#include "storage/bank_stats.h"

namespace visa::report {
namespace {

using nlohmann::json;

// A rate of no audits is null, not 0 (which would read as total disagreement).
json CellToJson(const AgreementCell& c) {
  auto rate = [](bool any, double v) { return any ? json(v) : json(nullptr); };
  return json{{"audits", c.audits},
              {"top1_agreement", rate(c.audits > 0, c.top1_rate())},
              {"in_confusion_agreement", rate(c.audits > 0, c.in_confusion_rate())},
              {"mean_confidence", rate(c.confidence_count > 0, c.mean_confidence())},
              {"mean_reliability", rate(c.reliability_count > 0, c.mean_reliability())}};
}

}  // namespace

GenerationCost CostFromRuns(const std::vector<storage::RunInfo>& runs) {
  GenerationCost c;
  c.runs = static_cast<int64_t>(runs.size());
  for (const storage::RunInfo& r : runs) {
    if (r.ended_unix_ms <= r.started_unix_ms) continue;  // running, or died
    c.wall_s += (r.ended_unix_ms - r.started_unix_ms) / 1000.0;
    c.committed += r.committed;
  }
  c.crops_per_s = c.wall_s > 0 ? c.committed / c.wall_s : 0;
  return c;
}

StatusOr<StatsReport> BuildStatsReport(const storage::Bank& bank) {
  StatsReport r;
  StatusOr<BankStats> stats = bank.Stats();
  if (!stats.ok()) return stats.status();
  r.stats = *stats;
  StatusOr<std::vector<storage::RunInfo>> runs = bank.Runs();
  if (!runs.ok()) return runs.status();
  r.cost = CostFromRuns(*runs);
  double latency_sum = 0;
  int64_t latency_n = 0;
  storage::ListFilter every_view;  // the cost of every VLM answer, re-audits included
  every_view.all_views = true;
  Status s = bank.ForEachAudit(
      every_view,
      [&](const AuditRecord& a) {
        ++r.cost.audits;
        r.cost.prompt_tokens += a.prompt_tokens;
        r.cost.completion_tokens += a.completion_tokens;
        if (a.latency_ms > 0) {
          latency_sum += a.latency_ms;
          ++latency_n;
        }
        return Status::Ok();
      },
      [&](const storage::UnreadableRecord& u) {
        if (r.cost.unreadable_keys.size() < kUnreadableKeysKept) {
          r.cost.unreadable_keys.push_back(u.audit_key);
        }
        ++r.cost.unreadable_records;
        return Status::Ok();
      });
  VISA_RETURN_IF_ERROR(s);
  r.cost.mean_latency_ms = latency_n > 0 ? latency_sum / latency_n : 0;
  StatusOr<int64_t> bytes = bank.DiskBytes();
  if (!bytes.ok()) return bytes.status();
  r.cost.bank_bytes = *bytes;
  return r;
}

std::string FormatStatsReport(const StatsReport& r, bool with_cost) {
  std::string o = storage::FormatStats(r.stats);
  if (!with_cost) return o;
  const GenerationCost& c = r.cost;
  char b[256];
  o += "\nGeneration cost\n";
  std::snprintf(b, sizeof b, "  runs                        %lld\n",
                static_cast<long long>(c.runs));
  o += b;
  std::snprintf(b, sizeof b, "  wall time                   %.1f s\n", c.wall_s);
  o += b;
  std::snprintf(b, sizeof b,
                "  crops/s                     %.2f (%lld committed by finished runs)\n",
                c.crops_per_s, static_cast<long long>(c.committed));
  o += b;
  std::snprintf(b, sizeof b, "  tokens (prompt/completion)  %lld / %lld\n",
                static_cast<long long>(c.prompt_tokens),
                static_cast<long long>(c.completion_tokens));
  o += b;
  std::snprintf(b, sizeof b, "  mean latency                %.1f ms\n", c.mean_latency_ms);
  o += b;
  std::snprintf(b, sizeof b, "  bank size                   %.2f MB (%.0f bytes per audit)\n",
                c.bank_bytes / 1e6, c.audits > 0 ? double(c.bank_bytes) / c.audits : 0.0);
  o += b;
  if (c.unreadable_records > 0) {
    std::snprintf(b, sizeof b,
                  "  unreadable records          %lld (not in the tokens or latency)\n",
                  static_cast<long long>(c.unreadable_records));
    o += b;
  }
  return o;
}

namespace {

json ReauditsToJson(const ReauditStats& r) {
  const auto rate = [](const AgreementCell& c) {
    return c.audits > 0 ? json(c.top1_rate()) : json(nullptr);
  };
  return json{{"held_views", r.held},
              {"reaudited_instances", r.reaudited},
              {"extra_vlm_calls", r.extra_audits},
              {"chosen_not_view0", r.chosen_not_view0},
              {"became_usable", r.became_usable},
              {"usable_before", r.usable_before},
              {"usable_after", r.usable_after},
              {"usable_tau_q", kUsableTauQ},
              {"usable_tau_r", kUsableTauR},
              {"closed_set_agreement_before", rate(r.before)},
              {"closed_set_agreement_after", rate(r.after)},
              {"usable_agreement_before", rate(r.usable_before_cell)},
              {"usable_agreement_after", rate(r.usable_after_cell)},
              {"before", CellToJson(r.before)},
              {"after", CellToJson(r.after)}};
}

}  // namespace

json StatsReportToJson(const StatsReport& r) {
  const BankStats& s = r.stats;
  json by_visibility = json::object();
  for (int v = 0; v < 3; ++v) {
    Visibility vis = static_cast<Visibility>(v);
    json cell = CellToJson(s.by_visibility[v]);
    cell["share"] = s.visibility_share(vis);
    by_visibility[std::string(VisibilityName(vis))] = cell;
  }
  json by_class = json::object();
  for (int c = 0; c < kNumObjectClasses; ++c) {
    json cell = CellToJson(s.by_class[c]);
    cell["rare"] = IsRare(ObjectClassAt(c));
    by_class[std::string(ObjectClassName(ObjectClassAt(c)))] = cell;
  }
  json by_reliability = json::array();
  for (int i = 0; i < kNumReliabilityBins; ++i) {
    json cell = CellToJson(s.by_reliability[i]);
    cell["bin"] = ReliabilityBinName(i);
    by_reliability.push_back(cell);
  }
  json by_status = json::object();
  for (int i = 0; i < 4; ++i) {
    by_status[std::string(AuditStatusName(static_cast<AuditStatus>(i)))] = s.by_status[i];
  }
  const GenerationCost& c = r.cost;
  return json{
      {"queue",
       {{"pending", s.pending},
        {"leased", s.leased},
        {"done", s.done},
        {"failed", s.failed},
        {"held", s.reaudits.held}}},
      {"reaudits", ReauditsToJson(s.reaudits)},
      {"diagnostics",
       {{"scenes_total", s.scenes_total},
        {"scenes_audited", s.scenes_audited},
        {"audited_instances", s.audited_instances},
        {"evaluated_audits", s.evaluated_audits},
        {"closed_set_agreement",
         s.overall.audits > 0 ? json(s.overall.top1_rate()) : json(nullptr)},
        {"overall", CellToJson(s.overall)},
        {"rare_class_audits", s.rare_class_audits},
        {"rare_class_fraction", s.rare_class_fraction()},
        {"parse_valid", s.parse_valid()},
        {"parse_valid_rate", s.parse_valid_rate()}}},
      {"by_status", by_status},
      {"by_visibility", by_visibility},
      {"by_class", by_class},
      {"by_reliability", by_reliability},
      {"generation_cost",
       {{"runs", c.runs},
        {"wall_s", c.wall_s},
        {"committed", c.committed},
        {"crops_per_s", c.crops_per_s},
        {"prompt_tokens", c.prompt_tokens},
        {"completion_tokens", c.completion_tokens},
        {"mean_latency_ms", c.mean_latency_ms},
        {"bank_bytes", c.bank_bytes},
        {"unreadable_records", c.unreadable_records},
        {"audits", c.audits}}},
  };
}

}  // namespace visa::report

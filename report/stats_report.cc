#include "report/stats_report.h"

#include <cstdio>

namespace visa::report {
namespace {

using nlohmann::json;

// A rate of no audits is null, not 0 (which would read as total disagreement).
json CellToJson(const storage::AgreementCell& c) {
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
  StatusOr<storage::BankStats> stats = bank.Stats();
  if (!stats.ok()) return stats.status();
  r.stats = *stats;
  StatusOr<std::vector<storage::RunInfo>> runs = bank.Runs();
  if (!runs.ok()) return runs.status();
  r.cost = CostFromRuns(*runs);
  double latency_sum = 0;
  int64_t latency_n = 0;
  Status s = bank.ForEachAudit({}, [&](const AuditRecord& a) {
    ++r.cost.audits;
    r.cost.prompt_tokens += a.prompt_tokens;
    r.cost.completion_tokens += a.completion_tokens;
    if (a.latency_ms > 0) {
      latency_sum += a.latency_ms;
      ++latency_n;
    }
    return Status::Ok();
  });
  VISA_RETURN_IF_ERROR(s);
  r.cost.mean_latency_ms = latency_n > 0 ? latency_sum / latency_n : 0;
  StatusOr<int64_t> bytes = bank.DiskBytes();
  if (!bytes.ok()) return bytes.status();
  r.cost.bank_bytes = *bytes;
  return r;
}

storage::AgreementCell CellFromProto(const v1::AgreementCell& c) {
  storage::AgreementCell a;
  a.audits = c.audits();
  a.top1_agree = c.top1_agree();
  a.in_confusion_agree = c.in_confusion_agree();
  a.confidence_count = a.reliability_count = c.audits();
  a.confidence_sum = c.mean_confidence() * c.audits();
  a.reliability_sum = c.mean_reliability() * c.audits();
  return a;
}

storage::BankStats StatsFromProto(const v1::GetStatsResponse& p) {
  storage::BankStats s;
  s.pending = p.pending();
  s.leased = p.leased();
  s.done = p.done();
  s.failed = p.failed();
  s.scenes_total = p.scenes_total();
  s.scenes_audited = p.scenes_audited();
  s.audited_instances = p.audited_instances();
  s.evaluated_audits = p.evaluated_audits();
  s.overall = CellFromProto(p.overall());
  for (const v1::VisibilityStats& v : p.visibilities()) {
    int i = static_cast<int>(v.visibility()) - 1;  // CLEAR = 1
    if (i >= 0 && i < 3) s.by_visibility[i] = CellFromProto(v.cell());
  }
  s.rare_class_audits = p.rare_class_audits();
  for (const v1::ClassStats& c : p.classes()) {
    int i = static_cast<int>(c.object_class()) - 1;  // BARRIER = 1
    if (i >= 0 && i < kNumObjectClasses) s.by_class[i] = CellFromProto(c.cell());
  }
  for (int i = 0; i < p.reliability_bins_size() && i < storage::kNumReliabilityBins; ++i) {
    s.by_reliability[i] = CellFromProto(p.reliability_bins(i).cell());
  }
  s.by_status = {p.valid(), p.repaired(), p.invalid(), p.failed_audits()};
  s.runs = p.runs();
  return s;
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
  return o;
}

json StatsReportToJson(const StatsReport& r) {
  const storage::BankStats& s = r.stats;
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
  for (int i = 0; i < storage::kNumReliabilityBins; ++i) {
    json cell = CellToJson(s.by_reliability[i]);
    cell["bin"] = storage::ReliabilityBinName(i);
    by_reliability.push_back(cell);
  }
  json by_status = json::object();
  for (int i = 0; i < 4; ++i) {
    by_status[std::string(AuditStatusName(static_cast<AuditStatus>(i)))] = s.by_status[i];
  }
  const GenerationCost& c = r.cost;
  return json{
      {"queue",
       {{"pending", s.pending}, {"leased", s.leased}, {"done", s.done}, {"failed", s.failed}}},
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
        {"audits", c.audits}}},
  };
}

}  // namespace visa::report

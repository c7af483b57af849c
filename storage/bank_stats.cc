#include "storage/bank_stats.h"

#include <cstdio>

namespace visa::storage {
namespace {

void AddTo(AgreementCell& c, bool top1, bool in_conf, const CanonicalAudit& a) {
  ++c.audits;
  c.top1_agree += top1;
  c.in_confusion_agree += in_conf;
  if (a.confidence) {
    c.confidence_sum += *a.confidence;
    ++c.confidence_count;
  }
  if (a.reliability) {
    c.reliability_sum += *a.reliability;
    ++c.reliability_count;
  }
}

std::string Pct(double share) {
  char b[32];
  std::snprintf(b, sizeof b, "%.1f%%", 100 * share);
  return b;
}

std::string Num(double v) {
  char b[32];
  std::snprintf(b, sizeof b, "%.2f", v);
  return b;
}

// A group without audits has no rate: "-", never a 0.0% that reads as total disagreement.
std::string Row(const std::string& name, const AgreementCell& c) {
  char b[160];
  const bool any = c.audits > 0;
  std::snprintf(b, sizeof b, "  %-22s %8lld %8s %9s %6s %6s\n", name.c_str(),
                static_cast<long long>(c.audits), any ? Pct(c.top1_rate()).c_str() : "-",
                any ? Pct(c.in_confusion_rate()).c_str() : "-",
                c.confidence_count > 0 ? Num(c.mean_confidence()).c_str() : "-",
                c.reliability_count > 0 ? Num(c.mean_reliability()).c_str() : "-");
  return b;
}

const char* kHeader = "  group                    audits    top-1  in-conf.  conf.   rel.\n";

}  // namespace

void AccumulateAudit(const AuditRecord& r, BankStats* s) {
  ++s->audited_instances;
  ++s->by_status[static_cast<int>(r.status)];
  if (!r.crop.annotation_class) return;
  ObjectClass gt = *r.crop.annotation_class;
  const CanonicalAudit& a = r.audit;
  bool top1 = a.cls && *a.cls == gt;
  bool in_conf = top1;
  if (!in_conf && a.confusions) {
    for (const Confusion& c : *a.confusions) in_conf = in_conf || c.cls == gt;
  }
  ++s->evaluated_audits;
  if (IsRare(gt)) ++s->rare_class_audits;
  AddTo(s->overall, top1, in_conf, a);
  AddTo(s->by_class[Index(gt)], top1, in_conf, a);
  if (a.visibility) AddTo(s->by_visibility[static_cast<int>(*a.visibility)], top1, in_conf, a);
  if (a.reliability) AddTo(s->by_reliability[ReliabilityBin(*a.reliability)], top1, in_conf, a);
}

std::string FormatStats(const BankStats& s) {
  std::string o;
  char b[200];
  o += "Queue\n";
  std::snprintf(b, sizeof b, "  pending %lld, leased %lld, done %lld, failed %lld; runs %lld\n",
                static_cast<long long>(s.pending), static_cast<long long>(s.leased),
                static_cast<long long>(s.done), static_cast<long long>(s.failed),
                static_cast<long long>(s.runs));
  o += b;
  o += "\nAudit diagnostics (paper Table 3)\n";
  std::snprintf(b, sizeof b, "  scene coverage              %lld / %lld\n",
                static_cast<long long>(s.scenes_audited), static_cast<long long>(s.scenes_total));
  o += b;
  std::snprintf(b, sizeof b, "  audited instances           %lld\n",
                static_cast<long long>(s.audited_instances));
  o += b;
  std::snprintf(b, sizeof b, "  evaluated object-class      %lld\n",
                static_cast<long long>(s.evaluated_audits));
  o += b;
  o += "  closed-set agreement        " +
       (s.overall.audits > 0 ? Pct(s.overall.top1_rate()) : std::string("-")) + "\n";
  o += "  clear / partial / poor      " + Pct(s.visibility_share(Visibility::kClear)) + " / " +
       Pct(s.visibility_share(Visibility::kPartial)) + " / " +
       Pct(s.visibility_share(Visibility::kPoor)) + "\n";
  o += "  rare-class audit fraction   " + Pct(s.rare_class_fraction()) + "\n";
  std::snprintf(b, sizeof b, "  parse-valid                 %s (%lld / %lld)\n",
                Pct(s.parse_valid_rate()).c_str(), static_cast<long long>(s.parse_valid()),
                static_cast<long long>(s.audited_instances));
  o += b;
  o += "\nBy visibility\n";
  o += kHeader;
  for (int v = 0; v < 3; ++v) {
    o += Row(std::string(VisibilityName(static_cast<Visibility>(v))), s.by_visibility[v]);
  }
  o += "\nBy annotation class (paper Table 7; * = rare)\n";
  o += kHeader;
  for (int c = 0; c < kNumObjectClasses; ++c) {
    ObjectClass cls = ObjectClassAt(c);
    o += Row(std::string(ObjectClassName(cls)) + (IsRare(cls) ? " *" : ""), s.by_class[c]);
  }
  o += "\nBy visual reliability (paper Table 8)\n";
  o += kHeader;
  for (int i = 0; i < kNumReliabilityBins; ++i) {
    o += Row(ReliabilityBinName(i), s.by_reliability[i]);
  }
  return o;
}

}  // namespace visa::storage

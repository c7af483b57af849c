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

namespace {

// Closed-set agreement of one audit with its annotation (top-1, in the confusions).
bool Evaluate(const AuditRecord& r, bool* top1, bool* in_conf) {
  if (!r.crop.annotation_class) return false;
  ObjectClass gt = *r.crop.annotation_class;
  const CanonicalAudit& a = r.audit;
  *top1 = a.cls && *a.cls == gt;
  *in_conf = *top1;
  if (!*in_conf && a.confusions) {
    for (const Confusion& c : *a.confusions) *in_conf = *in_conf || c.cls == gt;
  }
  return true;
}

void AddEvaluated(const AuditRecord& r, AgreementCell* all, AgreementCell* usable) {
  bool top1 = false, in_conf = false;
  if (!Evaluate(r, &top1, &in_conf)) return;
  AddTo(*all, top1, in_conf, r.audit);
  if (UsableForLosses(r)) AddTo(*usable, top1, in_conf, r.audit);
}

}  // namespace

void AccumulateReaudit(const AuditRecord& after, const AuditRecord* before, bool reaudited,
                       int chosen_rank, ReauditStats* s) {
  const AuditRecord& b = before ? *before : after;
  const bool usable_before = before != nullptr && UsableForLosses(b);
  const bool usable_after = UsableForLosses(after);
  s->usable_before += usable_before;
  s->usable_after += usable_after;
  s->chosen_not_view0 += chosen_rank >= 1;
  if (reaudited && !usable_before && usable_after) ++s->became_usable;
  if (before != nullptr) AddEvaluated(b, &s->before, &s->usable_before_cell);
  AddEvaluated(after, &s->after, &s->usable_after_cell);
}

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
  std::snprintf(b, sizeof b,
                "  pending %lld, leased %lld, done %lld, failed %lld, held %lld; runs %lld\n",
                static_cast<long long>(s.pending), static_cast<long long>(s.leased),
                static_cast<long long>(s.done), static_cast<long long>(s.failed),
                static_cast<long long>(s.reaudits.held), static_cast<long long>(s.runs));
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
  const ReauditStats& r = s.reaudits;
  const auto rate = [](const AgreementCell& c) {
    return c.audits > 0 ? Pct(c.top1_rate()) : std::string("-");
  };
  o += "\nRe-audits (next-best view; before = view 0, after = the chosen audit)\n";
  std::snprintf(b, sizeof b,
                "  held views                  %lld\n"
                "  instances re-audited        %lld\n"
                "  extra VLM calls             %lld\n"
                "  chosen audit not view 0     %lld\n"
                "  became usable               %lld (usable instances %lld -> %lld)\n",
                static_cast<long long>(r.held), static_cast<long long>(r.reaudited),
                static_cast<long long>(r.extra_audits), static_cast<long long>(r.chosen_not_view0),
                static_cast<long long>(r.became_usable), static_cast<long long>(r.usable_before),
                static_cast<long long>(r.usable_after));
  o += b;
  o += "  closed-set agreement        " + rate(r.before) + " -> " + rate(r.after) + "\n";
  o += "  ... of usable audits        " + rate(r.usable_before_cell) + " -> " +
       rate(r.usable_after_cell) + "\n";
  o += "\nBy visibility\n";
  o += kHeader;
  for (int v = 0; v < 3; ++v) {
    o += Row(std::string(VisibilityName(static_cast<Visibility>(v))), s.by_visibility[v]);
  }
  // A tracked object's crop (tracks/tracked_dataset.h) carries the tracker's class.
  o += "\nBy annotation class (paper Table 7; * = rare; for tracked objects, keys track-*, the "
       "tracker's class)\n";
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

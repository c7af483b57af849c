#include "trainer/box_target.h"

#include <algorithm>

namespace visa::trainer {

LossReasons ReasonsForAll(SkipReason r, const VisaOptions& o) {
  return {o.use_tax ? r : SkipReason::kLossOff, o.use_attr ? r : SkipReason::kLossOff,
          o.use_graph ? r : SkipReason::kLossOff};
}

BoxTarget TargetFromAudit(ObjectClass gt, const CanonicalAudit& a, const VisaOptions& o) {
  BoxTarget t;
  t.gt = gt;
  const bool filter = o.reliability_filtering;
  const std::optional<double>& r = a.reliability;
  const bool reliable = r.has_value() && (!filter || *r >= o.tau_r);

  if (a.cls && a.confidence && reliable && (!filter || *a.confidence >= o.tau_q)) {
    const double q = *a.confidence;
    t.s.fill(0);
    t.s[Index(*a.cls)] += q;
    if (a.confusions) {
      for (const Confusion& c : *a.confusions) t.s[Index(c.cls)] += c.confidence;
    }
    double sum = 0;
    for (double v : t.s) sum += v;
    if (sum > 0) {
      for (double& v : t.s) v /= sum;
    } else {
      t.s.fill(0);
      t.s[Index(*a.cls)] = 1;
    }
    t.tax = true;
    t.w_tax = o.reliability_weighting ? *r * std::max(q, o.q_weight_floor) : 1.0;
  }

  if (a.attributes && reliable) {
    t.attr = true;
    t.u = *a.attributes;
    t.w_attr = o.reliability_weighting ? *r : 1.0;
    bool any = std::any_of(t.u.begin(), t.u.end(), [](bool b) { return b; });
    if (any) {
      t.graph = true;
      t.r_graph = o.reliability_weighting ? *r : 1.0;
    }
  }
  // Why each loss cannot use the audit, in the order of the filters above.
  const SkipReason rel = !r                         ? SkipReason::kNoReliability
                         : (filter && *r < o.tau_r) ? SkipReason::kLowReliability
                                                    : SkipReason::kUsed;
  SkipReason tax = !(a.cls && a.confidence) ? SkipReason::kNoClass : rel;
  if (tax == SkipReason::kUsed && filter && *a.confidence < o.tau_q) {
    tax = SkipReason::kLowConfidence;
  }
  const SkipReason attr = !a.attributes ? SkipReason::kNoAttributes : rel;
  const SkipReason graph =
      attr == SkipReason::kUsed && !t.graph ? SkipReason::kEmptyAttributes : attr;
  t.why = {o.use_tax ? tax : SkipReason::kLossOff, o.use_attr ? attr : SkipReason::kLossOff,
           o.use_graph ? graph : SkipReason::kLossOff};
  t.vlm_class = a.cls;
  if (a.confusions) {
    for (const Confusion& c : *a.confusions) t.confusion_classes.push_back(c.cls);
  }
  return t;
}

}  // namespace visa::trainer

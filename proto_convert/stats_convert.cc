#include "proto_convert/stats_convert.h"

#include "proto_convert/proto_convert.h"

namespace visa::proto_convert {
namespace {

void CellToProto(const AgreementCell& c, v1::AgreementCell* out) {
  out->set_audits(c.audits);
  out->set_top1_agree(c.top1_agree);
  out->set_in_confusion_agree(c.in_confusion_agree);
  out->set_top1_rate(c.top1_rate());
  out->set_in_confusion_rate(c.in_confusion_rate());
  out->set_mean_confidence(c.mean_confidence());
  out->set_mean_reliability(c.mean_reliability());
}

AgreementCell CellFromProto(const v1::AgreementCell& c) {
  AgreementCell a;
  a.audits = c.audits();
  a.top1_agree = c.top1_agree();
  a.in_confusion_agree = c.in_confusion_agree();
  a.confidence_count = a.reliability_count = c.audits();
  a.confidence_sum = c.mean_confidence() * c.audits();
  a.reliability_sum = c.mean_reliability() * c.audits();
  return a;
}

}  // namespace

void ToProto(const BankStats& s, v1::GetStatsResponse* out) {
  out->set_pending(s.pending);
  out->set_leased(s.leased);
  out->set_done(s.done);
  out->set_failed(s.failed);
  out->set_scenes_total(s.scenes_total);
  out->set_scenes_audited(s.scenes_audited);
  out->set_audited_instances(s.audited_instances);
  out->set_evaluated_audits(s.evaluated_audits);
  CellToProto(s.overall, out->mutable_overall());
  for (int i = 0; i < 3; ++i) {
    Visibility v = static_cast<Visibility>(i);
    v1::VisibilityStats* vs = out->add_visibilities();
    vs->set_visibility(ToProto(v));
    vs->set_share(s.visibility_share(v));
    CellToProto(s.by_visibility[i], vs->mutable_cell());
  }
  out->set_rare_class_audits(s.rare_class_audits);
  out->set_rare_class_fraction(s.rare_class_fraction());
  for (int i = 0; i < kNumObjectClasses; ++i) {
    v1::ClassStats* cs = out->add_classes();
    cs->set_object_class(ToProto(ObjectClassAt(i)));
    CellToProto(s.by_class[i], cs->mutable_cell());
  }
  for (int i = 0; i < kNumReliabilityBins; ++i) {
    v1::ReliabilityBin* b = out->add_reliability_bins();
    b->set_name(ReliabilityBinName(i));
    CellToProto(s.by_reliability[i], b->mutable_cell());
  }
  out->set_valid(s.by_status[0]);
  out->set_repaired(s.by_status[1]);
  out->set_invalid(s.by_status[2]);
  out->set_failed_audits(s.by_status[3]);
  out->set_parse_valid_rate(s.parse_valid_rate());
  out->set_runs(s.runs);
  out->set_held(s.reaudits.held);
  const ReauditStats& r = s.reaudits;
  v1::ReauditStats* ro = out->mutable_reaudits();
  ro->set_reaudited_instances(r.reaudited);
  ro->set_extra_audits(r.extra_audits);
  ro->set_chosen_not_view0(r.chosen_not_view0);
  ro->set_became_usable(r.became_usable);
  ro->set_usable_before(r.usable_before);
  ro->set_usable_after(r.usable_after);
  CellToProto(r.before, ro->mutable_before());
  CellToProto(r.after, ro->mutable_after());
  CellToProto(r.usable_before_cell, ro->mutable_usable_before_cell());
  CellToProto(r.usable_after_cell, ro->mutable_usable_after_cell());
}

BankStats StatsFromProto(const v1::GetStatsResponse& p) {
  BankStats s;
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
  for (int i = 0; i < p.reliability_bins_size() && i < kNumReliabilityBins; ++i) {
    s.by_reliability[i] = CellFromProto(p.reliability_bins(i).cell());
  }
  s.by_status = {p.valid(), p.repaired(), p.invalid(), p.failed_audits()};
  s.runs = p.runs();
  ReauditStats& r = s.reaudits;
  const v1::ReauditStats& rp = p.reaudits();
  r.held = p.held();
  r.reaudited = rp.reaudited_instances();
  r.extra_audits = rp.extra_audits();
  r.chosen_not_view0 = rp.chosen_not_view0();
  r.became_usable = rp.became_usable();
  r.usable_before = rp.usable_before();
  r.usable_after = rp.usable_after();
  r.before = CellFromProto(rp.before());
  r.after = CellFromProto(rp.after());
  r.usable_before_cell = CellFromProto(rp.usable_before_cell());
  r.usable_after_cell = CellFromProto(rp.usable_after_cell());
  return s;
}

}  // namespace visa::proto_convert

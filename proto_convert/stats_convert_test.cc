// The stats mapping both ways: every figure reaches the message, and a message read back gives
// the same counts, rates and means (the sums are rebuilt from mean x audits).
#include "proto_convert/stats_convert.h"

#include <gtest/gtest.h>

namespace visa::proto_convert {
namespace {

AgreementCell Cell(int64_t audits, int64_t top1, int64_t in_conf, double conf, double rel) {
  AgreementCell c;
  c.audits = audits;
  c.top1_agree = top1;
  c.in_confusion_agree = in_conf;
  c.confidence_sum = conf * static_cast<double>(audits);
  c.confidence_count = audits;
  c.reliability_sum = rel * static_cast<double>(audits);
  c.reliability_count = audits;
  return c;
}

BankStats Figures() {
  BankStats s;
  s.pending = 7;
  s.leased = 2;
  s.done = 40;
  s.failed = 1;
  s.scenes_total = 9;
  s.scenes_audited = 4;
  s.audited_instances = 41;
  s.evaluated_audits = 40;
  s.overall = Cell(40, 30, 34, 0.8, 0.6);
  s.by_visibility = {Cell(20, 18, 19, 0.9, 0.7), Cell(15, 10, 12, 0.7, 0.5),
                     Cell(5, 2, 3, 0.5, 0.3)};
  s.rare_class_audits = 6;
  for (int i = 0; i < kNumObjectClasses; ++i) s.by_class[i] = Cell(i + 1, i, i, 0.1 * i, 0.05 * i);
  for (int i = 0; i < kNumReliabilityBins; ++i)
    s.by_reliability[i] = Cell(8, 8 - i, 8, 0.9, 0.2 * i);
  s.by_status = {30, 5, 4, 2};
  s.runs = 3;
  ReauditStats& r = s.reaudits;
  r.held = 11;
  r.reaudited = 5;
  r.extra_audits = 8;
  r.chosen_not_view0 = 4;
  r.became_usable = 3;
  r.usable_before = 20;
  r.usable_after = 23;
  r.before = Cell(40, 28, 30, 0.7, 0.5);
  r.after = Cell(40, 31, 33, 0.8, 0.6);
  r.usable_before_cell = Cell(20, 18, 19, 0.9, 0.7);
  r.usable_after_cell = Cell(23, 21, 22, 0.9, 0.7);
  return s;
}

void ExpectSameFigures(const AgreementCell& a, const AgreementCell& b) {
  EXPECT_EQ(a.audits, b.audits);
  EXPECT_EQ(a.top1_agree, b.top1_agree);
  EXPECT_EQ(a.in_confusion_agree, b.in_confusion_agree);
  EXPECT_DOUBLE_EQ(a.top1_rate(), b.top1_rate());
  EXPECT_DOUBLE_EQ(a.in_confusion_rate(), b.in_confusion_rate());
  EXPECT_NEAR(a.mean_confidence(), b.mean_confidence(), 1e-12);
  EXPECT_NEAR(a.mean_reliability(), b.mean_reliability(), 1e-12);
}

TEST(StatsConvertTest, EveryFigureReachesTheMessage) {
  const BankStats s = Figures();
  v1::GetStatsResponse p;
  ToProto(s, &p);
  EXPECT_EQ(p.pending(), 7);
  EXPECT_EQ(p.leased(), 2);
  EXPECT_EQ(p.done(), 40);
  EXPECT_EQ(p.failed(), 1);
  EXPECT_EQ(p.scenes_total(), 9);
  EXPECT_EQ(p.scenes_audited(), 4);
  EXPECT_EQ(p.overall().top1_agree(), 30);
  EXPECT_DOUBLE_EQ(p.overall().top1_rate(), 0.75);
  EXPECT_DOUBLE_EQ(p.overall().mean_confidence(), 0.8);
  ASSERT_EQ(p.visibilities_size(), 3);
  EXPECT_EQ(p.visibilities(0).visibility(), v1::VISIBILITY_CLEAR);
  EXPECT_DOUBLE_EQ(p.visibilities(0).share(), 0.5);
  EXPECT_EQ(p.visibilities(2).cell().audits(), 5);
  EXPECT_DOUBLE_EQ(p.rare_class_fraction(), 6.0 / 40);
  ASSERT_EQ(p.classes_size(), kNumObjectClasses);
  EXPECT_EQ(p.classes(0).object_class(), v1::OBJECT_CLASS_BARRIER);
  EXPECT_EQ(p.classes(3).cell().audits(), 4);
  ASSERT_EQ(p.reliability_bins_size(), kNumReliabilityBins);
  EXPECT_EQ(p.reliability_bins(4).name(), "[0.8, 1.0]");
  EXPECT_EQ(p.valid(), 30);
  EXPECT_EQ(p.repaired(), 5);
  EXPECT_EQ(p.invalid(), 4);
  EXPECT_EQ(p.failed_audits(), 2);
  EXPECT_DOUBLE_EQ(p.parse_valid_rate(), 35.0 / 41);
  EXPECT_EQ(p.runs(), 3);
}

TEST(StatsConvertTest, AMessageReadsBackAsTheSameFigures) {
  const BankStats s = Figures();
  v1::GetStatsResponse p;
  ToProto(s, &p);
  const BankStats back = StatsFromProto(p);
  EXPECT_EQ(back.pending, s.pending);
  EXPECT_EQ(back.leased, s.leased);
  EXPECT_EQ(back.done, s.done);
  EXPECT_EQ(back.failed, s.failed);
  EXPECT_EQ(back.scenes_total, s.scenes_total);
  EXPECT_EQ(back.scenes_audited, s.scenes_audited);
  EXPECT_EQ(back.audited_instances, s.audited_instances);
  EXPECT_EQ(back.evaluated_audits, s.evaluated_audits);
  EXPECT_EQ(back.rare_class_audits, s.rare_class_audits);
  EXPECT_EQ(back.by_status, s.by_status);
  EXPECT_EQ(back.runs, s.runs);
  ExpectSameFigures(back.overall, s.overall);
  for (int v = 0; v < 3; ++v) ExpectSameFigures(back.by_visibility[v], s.by_visibility[v]);
  for (int c = 0; c < kNumObjectClasses; ++c) ExpectSameFigures(back.by_class[c], s.by_class[c]);
  for (int i = 0; i < kNumReliabilityBins; ++i) {
    ExpectSameFigures(back.by_reliability[i], s.by_reliability[i]);
  }
  EXPECT_DOUBLE_EQ(back.visibility_share(Visibility::kPartial), 15.0 / 40);
  const ReauditStats& r = back.reaudits;
  EXPECT_EQ(p.held(), 11);
  EXPECT_EQ(r.held, 11);
  EXPECT_EQ(r.reaudited, 5);
  EXPECT_EQ(r.extra_audits, 8);
  EXPECT_EQ(r.chosen_not_view0, 4);
  EXPECT_EQ(r.became_usable, 3);
  EXPECT_EQ(r.usable_before, 20);
  EXPECT_EQ(r.usable_after, 23);
  ExpectSameFigures(r.before, s.reaudits.before);
  ExpectSameFigures(r.after, s.reaudits.after);
  ExpectSameFigures(r.usable_before_cell, s.reaudits.usable_before_cell);
  ExpectSameFigures(r.usable_after_cell, s.reaudits.usable_after_cell);
}

TEST(StatsConvertTest, UnknownEnumValuesAndExtraBinsAreIgnored) {
  v1::GetStatsResponse p;
  v1::VisibilityStats* v = p.add_visibilities();
  v->set_visibility(static_cast<v1::Visibility>(42));
  v->mutable_cell()->set_audits(5);
  v1::ClassStats* c = p.add_classes();
  c->set_object_class(v1::OBJECT_CLASS_UNSPECIFIED);
  c->mutable_cell()->set_audits(6);
  for (int i = 0; i < kNumReliabilityBins + 2; ++i)
    p.add_reliability_bins()->mutable_cell()->set_audits(i + 1);
  const BankStats s = StatsFromProto(p);
  for (const AgreementCell& cell : s.by_visibility) EXPECT_EQ(cell.audits, 0);
  for (const AgreementCell& cell : s.by_class) EXPECT_EQ(cell.audits, 0);
  EXPECT_EQ(s.by_reliability[kNumReliabilityBins - 1].audits, kNumReliabilityBins);
}

}  // namespace
}  // namespace visa::proto_convert

// The diagnostics on hand-made audits whose figures are worked out by hand below.
#include "storage/bank_stats.h"

#include <gtest/gtest.h>

#include "storage/bank.h"
#include "storage/sample_records.h"
#include "storage/test_bank.h"
#include "tests/tooling/subprocess.h"

namespace visa::storage {
namespace {

AuditRecord Make(const std::string& key, const std::string& scene, std::optional<ObjectClass> gt,
                 std::optional<ObjectClass> cls, std::vector<ObjectClass> confusions,
                 std::optional<Visibility> vis, std::optional<double> conf,
                 std::optional<double> rel, AuditStatus status = AuditStatus::kValid) {
  AuditRecord r;
  r.crop.audit_key = key;
  r.crop.instance_token = key;
  r.crop.scene_token = scene;
  r.crop.annotation_class = gt;
  r.audit.cls = cls;
  std::vector<Confusion> c;
  for (ObjectClass x : confusions) c.push_back({x, 0.2});
  r.audit.confusions = c;
  r.audit.visibility = vis;
  r.audit.confidence = conf;
  r.audit.reliability = rel;
  r.status = status;
  return r;
}

std::vector<AuditRecord> Fixture() {
  using C = ObjectClass;
  using V = Visibility;
  return {
      // key  scene  gt           audited       confusions   vis         conf  rel
      Make("a", "s1", C::kCar, C::kCar, {}, V::kClear, 0.9, 0.9),                 // agree
      Make("b", "s1", C::kCar, C::kTruck, {C::kCar}, V::kPartial, 0.5, 0.5),      // in-conf
      Make("c", "s1", C::kBus, C::kTruck, {C::kTrailer}, V::kPartial, 0.7, 0.1),  // neither
      Make("d", "s2", C::kBus, C::kBus, {}, V::kPoor, 0.3, 0.3),                  // agree
      Make("e", "s2", C::kTrafficCone, std::nullopt, {}, std::nullopt, std::nullopt, std::nullopt,
           AuditStatus::kInvalid),  // invalid: counted, disagrees
      Make("f", "s2", std::nullopt, C::kCar, {}, V::kClear, 1.0, 1.0,
           AuditStatus::kRepaired),  // no annotation class: not evaluated
  };
}

TEST(BankStatsTest, FiguresOfAHandMadeSet) {
  BankStats s;
  for (const auto& r : Fixture()) AccumulateAudit(r, &s);
  EXPECT_EQ(s.audited_instances, 6);
  EXPECT_EQ(s.evaluated_audits, 5);
  EXPECT_EQ(s.overall.top1_agree, 2);          // a, d
  EXPECT_EQ(s.overall.in_confusion_agree, 3);  // a, b, d
  EXPECT_DOUBLE_EQ(s.overall.top1_rate(), 0.4);
  EXPECT_EQ(s.rare_class_audits, 3);  // c, d (bus), e (traffic cone)
  EXPECT_DOUBLE_EQ(s.rare_class_fraction(), 0.6);
  // Visibility over the 4 evaluated audits that state one: clear a, partial b c, poor d.
  EXPECT_DOUBLE_EQ(s.visibility_share(Visibility::kClear), 0.25);
  EXPECT_DOUBLE_EQ(s.visibility_share(Visibility::kPartial), 0.5);
  EXPECT_EQ(s.by_visibility[1].top1_agree, 0);
  EXPECT_EQ(s.by_visibility[1].in_confusion_agree, 1);
  EXPECT_DOUBLE_EQ(s.by_visibility[1].mean_confidence(), 0.6);
  EXPECT_DOUBLE_EQ(s.by_visibility[1].mean_reliability(), 0.3);
  // Per class.
  const AgreementCell& bus = s.by_class[Index(ObjectClass::kBus)];
  EXPECT_EQ(bus.audits, 2);
  EXPECT_EQ(bus.top1_agree, 1);
  EXPECT_DOUBLE_EQ(bus.mean_confidence(), 0.5);
  EXPECT_EQ(s.by_class[Index(ObjectClass::kTrafficCone)].audits, 1);
  EXPECT_EQ(s.by_class[Index(ObjectClass::kTrafficCone)].confidence_count, 0);
  // Reliability bins: 0.1 -> bin 0, 0.3 -> 1, 0.5 -> 2, 0.9 -> 4.
  EXPECT_EQ(s.by_reliability[0].audits, 1);
  EXPECT_EQ(s.by_reliability[1].audits, 1);
  EXPECT_EQ(s.by_reliability[2].audits, 1);
  EXPECT_EQ(s.by_reliability[3].audits, 0);
  EXPECT_EQ(s.by_reliability[4].audits, 1);
  EXPECT_EQ(s.by_reliability[4].top1_agree, 1);
  // Parse validity.
  EXPECT_EQ(s.parse_valid(), 5);
  EXPECT_DOUBLE_EQ(s.parse_valid_rate(), 5.0 / 6);
}

TEST(BankStatsTest, BinEdges) {
  EXPECT_EQ(ReliabilityBin(0.0), 0);
  // Each edge belongs to the bin above it ([a, b)), the last bin is closed ([0.8, 1.0]).
  const double edges[] = {0.2, 0.4, 0.6, 0.8};
  for (int b = 0; b < 4; ++b) {
    EXPECT_EQ(ReliabilityBin(edges[b] - 1e-9), b) << edges[b];
    EXPECT_EQ(ReliabilityBin(edges[b]), b + 1) << edges[b];
  }
  EXPECT_EQ(ReliabilityBin(0.2), 1);
  EXPECT_EQ(ReliabilityBin(0.7999), 3);
  EXPECT_EQ(ReliabilityBin(0.8), 4);
  EXPECT_EQ(ReliabilityBin(1.0), 4);
  EXPECT_EQ(ReliabilityBinName(4), "[0.8, 1.0]");
}

TEST(BankStatsTest, TheBankComputesTheSameFiguresAndScenesAndQueue) {
  BankOptions o;
  o.create_shards = 3;
  auto bank = Bank::Open(visa::testing::MakeTempDir("stats_bank"), o);
  ASSERT_TRUE(bank.ok());
  ASSERT_TRUE((*bank)->CommitAudits(Fixture()).ok());
  // A queued crop of a third scene, not audited yet.
  CropRecord c = SampleCrop(1, 0);
  c.scene_token = "s3";
  ASSERT_TRUE((*bank)->Enqueue({{c, SampleJpeg(1, 0)}}, false).ok());
  auto s = (*bank)->Stats();
  ASSERT_TRUE(s.ok()) << s.status().ToString();
  BankStats want;
  for (const auto& r : Fixture()) AccumulateAudit(r, &want);
  ExpectSameCell(s->overall, want.overall);
  for (int i = 0; i < kNumObjectClasses; ++i) ExpectSameCell(s->by_class[i], want.by_class[i]);
  for (int i = 0; i < 3; ++i) ExpectSameCell(s->by_visibility[i], want.by_visibility[i]);
  for (int i = 0; i < kNumReliabilityBins; ++i) {
    ExpectSameCell(s->by_reliability[i], want.by_reliability[i]);
  }
  EXPECT_EQ(s->by_status, want.by_status);
  EXPECT_EQ(s->scenes_total, 3);
  EXPECT_EQ(s->scenes_audited, 2);
  EXPECT_EQ(s->pending, 1);
  EXPECT_EQ(s->done, 6);
  std::string text = FormatStats(*s);
  EXPECT_NE(text.find("scene coverage              2 / 3"), std::string::npos) << text;
  EXPECT_NE(text.find("closed-set agreement        40.0%"), std::string::npos) << text;
  EXPECT_NE(text.find("parse-valid                 83.3% (5 / 6)"), std::string::npos) << text;
}

}  // namespace
}  // namespace visa::storage

namespace visa::storage {
namespace {

TEST(BankStatsTest, ReauditFiguresCountBeforeAndAfterPerInstance) {
  using C = ObjectClass;
  using V = Visibility;
  ReauditStats s;
  // Re-audited: view 0 wrong and below tau_r, the chosen view right and usable.
  const AuditRecord v0 = Make("x", "s", C::kBus, C::kTruck, {}, V::kPoor, 0.5, 0.1);
  const AuditRecord v1 = Make("x#v1", "s", C::kBus, C::kBus, {}, V::kClear, 0.9, 0.8);
  AccumulateReaudit(v1, &v0, /*reaudited=*/true, /*chosen_rank=*/1, &s);
  // Never re-audited: counts the same before and after.
  const AuditRecord y = Make("y", "s", C::kCar, C::kCar, {}, V::kClear, 0.9, 0.9);
  AccumulateReaudit(y, &y, false, 0, &s);
  EXPECT_EQ(s.became_usable, 1);
  EXPECT_EQ(s.usable_before, 1);
  EXPECT_EQ(s.usable_after, 2);
  EXPECT_EQ(s.chosen_not_view0, 1);
  EXPECT_EQ(s.before.audits, 2);
  EXPECT_EQ(s.before.top1_agree, 1);
  EXPECT_EQ(s.after.top1_agree, 2);
  EXPECT_EQ(s.usable_before_cell.audits, 1);
  BankStats b;
  b.reaudits = s;
  b.reaudits.reaudited = 1;
  b.reaudits.extra_audits = 1;
  const std::string text = FormatStats(b);
  EXPECT_NE(text.find("instances re-audited        1"), std::string::npos) << text;
  EXPECT_NE(text.find("closed-set agreement        50.0% -> 100.0%"), std::string::npos) << text;
}

}  // namespace
}  // namespace visa::storage

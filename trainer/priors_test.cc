#include "trainer/priors.h"

#include <gtest/gtest.h>

#include "trainer/box_target.h"
#include "trainer/test_util.h"

namespace visa::trainer {
namespace {

using C = ObjectClass;
using testing::Attrs;
using testing::MakeAudit;

TEST(PriorsTest, HandCraftedNeighboursSmoothOverTheNeighbours) {
  VisaOptions o;
  CanonicalAudit a = PriorAudit(Prior::kHandCraftedNeighbours, C::kBus, o, nullptr, 0);
  BoxTarget t = TargetFromAudit(C::kBus, a, o);
  ASSERT_TRUE(t.tax);
  EXPECT_NEAR(t.s[Index(C::kBus)], 0.6, 1e-12);
  EXPECT_NEAR(t.s[Index(C::kTruck)], 0.2, 1e-12);
  EXPECT_NEAR(t.s[Index(C::kTrailer)], 0.2, 1e-12);
  EXPECT_EQ(t.u, DefaultAttributeMatrix().Row(C::kBus));
  EXPECT_DOUBLE_EQ(t.w_tax, 0.6);  // r = 1, q = 0.6
}

TEST(PriorsTest, GtClassAttributesAreTheMatrixRow) {
  VisaOptions o;
  for (int c = 0; c < kNumObjectClasses; ++c) {
    CanonicalAudit a = PriorAudit(Prior::kGtClassAttributes, ObjectClassAt(c), o, nullptr, 0);
    BoxTarget t = TargetFromAudit(ObjectClassAt(c), a, o);
    EXPECT_EQ(t.u, DefaultAttributeMatrix().Row(ObjectClassAt(c)));
    EXPECT_DOUBLE_EQ(t.s[c], 1.0);
    EXPECT_TRUE(t.graph);
  }
}

TEST(PriorsTest, DatasetConfusionPriorAveragesTheBank) {
  VisaOptions o;
  std::vector<AuditRecord> recs(4);
  recs[0].audit = MakeAudit(C::kBus, 1.0, 0.9, {}, Attrs({Attribute::kLongBody}));
  recs[1].audit = MakeAudit(C::kTruck, 0.5, 0.9, {{C::kBus, 0.5}}, Attrs({Attribute::kLongBody}));
  recs[2].audit = MakeAudit(C::kCar, 1.0, 0.1, {}, Attrs({}));  // unreliable: not counted
  recs[3].audit = MakeAudit(C::kCar, 1.0, 0.9, {}, Attrs({}));
  for (int i = 0; i < 4; ++i) {
    recs[i].status = AuditStatus::kValid;
    recs[i].crop.annotation_class = i < 3 ? C::kBus : C::kCar;
  }
  DatasetConfusionPrior d = BuildDatasetConfusionPrior(recs, o);
  EXPECT_EQ(d.audits[Index(C::kBus)], 2);
  EXPECT_NEAR(d.dist[Index(C::kBus)][Index(C::kBus)], 0.75, 1e-12);
  EXPECT_NEAR(d.dist[Index(C::kBus)][Index(C::kTruck)], 0.25, 1e-12);
  EXPECT_TRUE(d.attributes[Index(C::kBus)][Index(Attribute::kLongBody)]);
  CanonicalAudit a = PriorAudit(Prior::kDatasetConfusion, C::kBus, o, &d, 0);
  BoxTarget t = TargetFromAudit(C::kBus, a, o);
  EXPECT_NEAR(t.s[Index(C::kBus)], 0.75, 1e-12);
  EXPECT_NEAR(t.s[Index(C::kTruck)], 0.25, 1e-12);
  // A class the bank never saw falls back to its GT attributes.
  CanonicalAudit cone = PriorAudit(Prior::kDatasetConfusion, C::kTrafficCone, o, &d, 0);
  EXPECT_EQ(*cone.attributes, DefaultAttributeMatrix().Row(C::kTrafficCone));
}

TEST(PriorsTest, RandomConfusionPriorIsSeededAndValid) {
  VisaOptions o;
  CanonicalAudit a = PriorAudit(Prior::kRandomConfusion, C::kCar, o, nullptr, 1);
  EXPECT_EQ(a, PriorAudit(Prior::kRandomConfusion, C::kCar, o, nullptr, 1));
  int differ = 0;
  for (uint64_t s = 2; s < 20; ++s) {
    differ += !(PriorAudit(Prior::kRandomConfusion, C::kCar, o, nullptr, s) == a);
    CanonicalAudit b = PriorAudit(Prior::kRandomConfusion, C::kCar, o, nullptr, s);
    ASSERT_EQ(b.confusions->size(), 3u);
    EXPECT_GE(*b.confidence, 0.2);
    for (const Confusion& c : *b.confusions) EXPECT_NE(c.cls, *b.cls);
    EXPECT_TRUE(TargetFromAudit(C::kCar, b, o).tax);
  }
  EXPECT_GT(differ, 15);
}

}  // namespace
}  // namespace visa::trainer

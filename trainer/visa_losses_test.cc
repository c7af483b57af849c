#include "trainer/visa_losses.h"

#include <gtest/gtest.h>

#include <cmath>
#include <functional>

#include "trainer/test_util.h"

namespace visa::trainer {
namespace {

using testing::Attrs;
using testing::MakeAudit;
using testing::RandomLogits;
using A = Attribute;
using C = ObjectClass;

constexpr int kClasses = 18;

// A frame of boxes owning their logits.
struct Scenario {
  std::vector<std::vector<double>> logits;
  std::vector<LossBox> boxes;
  void Add(ObjectClass gt, const CanonicalAudit& audit, const VisaOptions& o, int n_inst,
           int n_graph, uint32_t seed, uint64_t priority, double scale = 2) {
    logits.push_back(RandomLogits(n_inst, kClasses, seed, scale));
    LossBox b;
    b.target = TargetFromAudit(gt, audit, o);
    b.n_inst = n_inst;
    b.n_graph = n_graph;
    b.priority = priority;
    boxes.push_back(b);
    Relink();
  }
  void Relink() {
    for (size_t i = 0; i < boxes.size(); ++i) boxes[i].logits = logits[i].data();
  }
  LossOutput Run(const VisaOptions& o) const {
    StatusOr<LossOutput> r = ComputeVisaLosses(boxes, kClasses, o, 7);
    EXPECT_TRUE(r.ok()) << r.status().ToString();
    return r.ok() ? *r : LossOutput{};
  }
};

// A frame with every kind of box: confusions, a graph subset smaller than the instance set,
// an unreliable audit, a low-confidence one, compatible and incompatible pairs.
Scenario MixedScenario(const VisaOptions& o) {
  Scenario s;
  s.Add(C::kBus,
        MakeAudit(C::kBus, 0.8, 0.9, {{C::kTruck, 0.3}, {C::kTrailer, 0.1}},
                  Attrs({A::kVehicleLike, A::kLargeVehicle, A::kLongBody})),
        o, 9, 5, 11, 3);
  s.Add(C::kTruck,
        MakeAudit(C::kTrailer, 0.5, 0.6, {{C::kTruck, 0.4}},
                  Attrs({A::kVehicleLike, A::kLargeVehicle, A::kBoxShapedObject})),
        o, 6, 6, 12, 1);
  s.Add(C::kTrafficCone,
        MakeAudit(C::kTrafficCone, 0.9, 0.8, {},
                  Attrs({A::kTrafficControlObject, A::kThinVerticalObject})),
        o, 5, 5, 13, 4);
  s.Add(C::kMotorcycle,
        MakeAudit(C::kBicycle, 0.6, 0.7, {{C::kMotorcycle, 0.5}},
                  Attrs({A::kTwoWheeler, A::kVulnerableRoadUser})),
        o, 7, 4, 14, 2);
  s.Add(C::kPedestrian,
        MakeAudit(C::kPedestrian, 0.15, 0.5, {},  // q below tau_q: no L_tax
                  Attrs({A::kVulnerableRoadUser, A::kThinVerticalObject})),
        o, 4, 4, 15, 5);
  s.Add(C::kCar, MakeAudit(C::kCar, 0.9, 0.1, {}, Attrs({A::kVehicleLike})),  // unreliable
        o, 4, 4, 16, 6);
  return s;
}

// Central finite difference of f at x, fourth order (stencil -2h, -h, h, 2h), h = 1e-3: its
// truncation (~h^4) and rounding (~1e-16 / h) errors are both near 1e-12 in double.
double CentralDifference(double* x, const std::function<double()>& f) {
  const double keep = *x, h = 1e-3;
  auto at = [&](double d) {
    *x = keep + d;
    return f();
  };
  double d = (8 * (at(h) - at(-h)) - (at(2 * h) - at(-2 * h))) / (12 * h);
  *x = keep;
  return d;
}

// Max relative error of the analytic gradient against central differences, over entries
// whose magnitude is not negligible, and the relative error of the whole vector.
void ExpectGradientMatches(Scenario s, const VisaOptions& o) {
  s.Relink();  // the copy's pointers must be its own
  LossOutput base = s.Run(o);
  double max_rel = 0, diff2 = 0, norm2 = 0;
  int checked = 0;
  for (size_t b = 0; b < s.boxes.size(); ++b) {
    for (size_t k = 0; k < s.logits[b].size(); ++k) {
      double fd = CentralDifference(&s.logits[b][k], [&] { return s.Run(o).total; });
      double an = base.grads[b].empty() ? 0.0 : base.grads[b][k];
      diff2 += (an - fd) * (an - fd);
      norm2 += fd * fd;
      if (std::abs(fd) > 1e-7) {
        max_rel = std::max(max_rel, std::abs(an - fd) / std::abs(fd));
        ++checked;
      }
    }
  }
  ASSERT_GT(checked, 20);
  EXPECT_LE(max_rel, 1e-4);
  EXPECT_LE(std::sqrt(diff2 / norm2), 1e-4);
}

VisaOptions Only(bool tax, bool attr, bool graph) {
  VisaOptions o;
  o.use_tax = tax;
  o.use_attr = attr;
  o.use_graph = graph;
  o.lambda_tax = o.lambda_attr = o.lambda_graph = 1.0;  // gradients of order 1 for the check
  return o;
}

TEST(VisaLossesGradientTest, TaxonomyMatchesFiniteDifferences) {
  VisaOptions o = Only(true, false, false);
  ExpectGradientMatches(MixedScenario(o), o);
}

TEST(VisaLossesGradientTest, AttributesMatchFiniteDifferences) {
  VisaOptions o = Only(false, true, false);
  ExpectGradientMatches(MixedScenario(o), o);
}

TEST(VisaLossesGradientTest, GraphMatchesFiniteDifferences) {
  VisaOptions o = Only(false, false, true);
  Scenario s = MixedScenario(o);
  LossOutput out = s.Run(o);
  ASSERT_GT(out.positive_edges, 0);
  ASSERT_GT(out.negative_edges, 0);
  int active_negative = 0;
  for (const GraphEdge& e : out.edges) active_negative += !e.positive && e.rho > o.margin;
  ASSERT_GT(active_negative, 0) << "the hinge must be active on some edge to be checked";
  ExpectGradientMatches(s, o);
}

TEST(VisaLossesGradientTest, TotalWithPaperWeightsMatchesFiniteDifferences) {
  VisaOptions o;  // lambdas 0.03 / 0.02 / 0.005
  ExpectGradientMatches(MixedScenario(o), o);
}

TEST(VisaLossesGradientTest, AblationsKeepExactGradients) {
  for (int variant = 0; variant < 2; ++variant) {
    VisaOptions o = Only(true, true, true);
    if (variant == 0) o.reliability_weighting = false;
    if (variant == 1) o.reliability_filtering = false;
    ExpectGradientMatches(MixedScenario(o), o);
  }
}

TEST(VisaLossesGradientTest, RawAttributeProjectionKeepsExactGradients) {
  for (bool graph : {false, true}) {
    VisaOptions o = Only(false, !graph, graph);
    o.attribute_projection = AttributeProjection::kRaw;
    ExpectGradientMatches(MixedScenario(o), o);
  }
}

// ---- Small cases by hand.

// Two voxels with zero logits over 11 channels: every pooled probability is 1/11.
Scenario Uniform11(ObjectClass gt, const CanonicalAudit& a, const VisaOptions& o) {
  Scenario s;
  s.logits.push_back(std::vector<double>(2 * 11, 0.0));
  LossBox b;
  b.target = TargetFromAudit(gt, a, o);
  b.n_inst = b.n_graph = 2;
  s.boxes.push_back(b);
  s.Relink();
  return s;
}

TEST(VisaLossesHandTest, TaxonomyOfAUniformPrediction) {
  VisaOptions o;
  o.use_attr = o.use_graph = false;
  CanonicalAudit a = MakeAudit(C::kTruck, 0.8, 0.9, {{C::kBus, 0.2}}, Attrs({A::kVehicleLike}));
  Scenario s = Uniform11(C::kCar, a, o);
  // s = {truck 0.8, bus 0.2}; t = 0.8 car + 0.16 truck + 0.04 bus; w = 0.9 * 0.8.
  const BoxTarget& t = s.boxes[0].target;
  EXPECT_DOUBLE_EQ(t.s[Index(C::kTruck)], 0.8);
  EXPECT_DOUBLE_EQ(t.s[Index(C::kBus)], 0.2);
  EXPECT_DOUBLE_EQ(t.w_tax, 0.72);
  StatusOr<LossOutput> r = ComputeVisaLosses(s.boxes, 11, o, 0);
  ASSERT_TRUE(r.ok());
  EXPECT_NEAR(r->tax, 0.72 * std::log(11.0), 1e-12);
  EXPECT_NEAR(r->total, 0.03 * 0.72 * std::log(11.0), 1e-12);
  EXPECT_EQ(r->tax_boxes, 1);
  // dz_vk = lambda w (1 - 11 t_k) / 22 (k = car channel 4: t = 0.8; channel 0: t = 0).
  const double lw = 0.03 * 0.72;
  EXPECT_NEAR(r->grads[0][4], lw * (1 - 11 * 0.8) / 22, 1e-14);
  EXPECT_NEAR(r->grads[0][10], lw * (1 - 11 * 0.16) / 22, 1e-14);
  EXPECT_NEAR(r->grads[0][3], lw * (1 - 11 * 0.04) / 22, 1e-14);
  EXPECT_NEAR(r->grads[0][11 + 0], lw / 22, 1e-14);
}

TEST(VisaLossesHandTest, AConfusionNamingTheAuditedClassAddsToIt) {
  VisaOptions o;
  // truck q 0.6 with truck 0.3 and bus 0.1 as confusions: s = (0.9 truck, 0.1 bus) / 1.0.
  CanonicalAudit a =
      MakeAudit(C::kTruck, 0.6, 0.9, {{C::kTruck, 0.3}, {C::kBus, 0.1}}, Attrs({A::kVehicleLike}));
  BoxTarget t = TargetFromAudit(C::kTruck, a, o);
  ASSERT_TRUE(t.tax);
  EXPECT_NEAR(t.s[Index(C::kTruck)], 0.9, 1e-12);
  EXPECT_NEAR(t.s[Index(C::kBus)], 0.1, 1e-12);
}

TEST(VisaLossesHandTest, AttributesOfAUniformPrediction) {
  VisaOptions o;
  o.use_tax = o.use_graph = false;
  // u = the car row {vehicle_like, box_shaped_object}; uniform p_obj gives u_hat_a = (classes
  // with a) / 10 = vl .6, large .4, long .3, box .4, two .2, vru .3, tco .2, constr .2,
  // static .2, thin .3 (the default M of core/taxonomy.h).
  CanonicalAudit a =
      MakeAudit(C::kCar, 0.9, 0.7, {}, Attrs({A::kVehicleLike, A::kBoxShapedObject}));
  Scenario s = Uniform11(C::kCar, a, o);
  StatusOr<LossOutput> r = ComputeVisaLosses(s.boxes, 11, o, 0);
  ASSERT_TRUE(r.ok());
  double bce = -(std::log(0.6) + std::log(0.6) + std::log(0.7) + std::log(0.4) + std::log(0.8) +
                 std::log(0.7) + std::log(0.8) + std::log(0.8) + std::log(0.8) + std::log(0.7)) /
               10;
  EXPECT_NEAR(r->boxes[0].attr_term, bce, 1e-12);
  EXPECT_NEAR(r->attr, 0.7 * bce, 1e-12);
  EXPECT_NEAR(r->total, 0.02 * 0.7 * bce, 1e-12);
  EXPECT_NEAR(r->boxes[0].u_hat[Index(A::kLongBody)], 0.3, 1e-12);

  // The raw projection: the object channels hold 10/11 of the mass, so u_hat_a = (classes with
  // a) / 11 and the complement is 1 - u_hat_a (not p^T (1 - M) = 10/11 - u_hat_a).
  o.attribute_projection = AttributeProjection::kRaw;
  StatusOr<LossOutput> raw = ComputeVisaLosses(s.boxes, 11, o, 0);
  ASSERT_TRUE(raw.ok());
  const double k = 11;
  double raw_bce = -(std::log(6 / k) + std::log(1 - 4 / k) + std::log(1 - 3 / k) + std::log(4 / k) +
                     std::log(1 - 2 / k) + std::log(1 - 3 / k) + std::log(1 - 2 / k) +
                     std::log(1 - 2 / k) + std::log(1 - 2 / k) + std::log(1 - 3 / k)) /
                   10;
  EXPECT_NEAR(raw->boxes[0].attr_term, raw_bce, 1e-12);
  EXPECT_NEAR(raw->boxes[0].u_hat[Index(A::kLongBody)], 3 / k, 1e-12);
}

// Box logits that put (almost) all mass on one class: u_hat = that class's row of M.
Scenario Peaked(std::initializer_list<std::pair<ObjectClass, CanonicalAudit>> items,
                const VisaOptions& o) {
  Scenario s;
  for (const auto& [cls, audit] : items) {
    std::vector<double> z(3 * kClasses, 0.0);
    for (int v = 0; v < 3; ++v) z[v * kClasses + OccupancyLabel(cls)] = 60;
    s.logits.push_back(z);
    LossBox b;
    b.target = TargetFromAudit(cls, audit, o);
    b.n_inst = b.n_graph = 3;
    b.priority = s.boxes.size();
    s.boxes.push_back(b);
  }
  s.Relink();
  return s;
}

TEST(VisaLossesHandTest, GraphEdgesAndLoss) {
  VisaOptions o;
  o.use_tax = o.use_attr = false;
  const auto& m = DefaultAttributeMatrix();
  // bus/car: Jaccard of their M rows = 2/4 -> positive, rho = 2 / (2 sqrt 2); cone vs both:
  // Jaccard 0 and incompatible -> negative, rho = 0 (no hinge).
  Scenario s =
      Peaked({{C::kBus, MakeAudit(C::kBus, 0.9, 0.9, {}, m.Row(C::kBus))},
              {C::kCar, MakeAudit(C::kCar, 0.9, 0.5, {}, m.Row(C::kCar))},
              {C::kTrafficCone, MakeAudit(C::kTrafficCone, 0.9, 0.7, {}, m.Row(C::kTrafficCone))}},
             o);
  LossOutput r = s.Run(o);
  EXPECT_EQ(r.graph_nodes, 3);
  EXPECT_EQ(r.positive_edges, 1);
  EXPECT_EQ(r.negative_edges, 2);
  // w: bus-car min(.9,.5) = .5, bus-cone .7, car-cone .5; Z = 1.7.
  EXPECT_NEAR(r.edge_weight, 1.7, 1e-12);
  EXPECT_NEAR(r.graph, 0.5 * (1 - 1 / std::sqrt(2.0)) / 1.7, 1e-9);
  EXPECT_NEAR(r.total, 0.005 * r.graph, 1e-15);
}

TEST(VisaLossesHandTest, CompatibilityMakesAnAmbiguousPairPositive) {
  VisaOptions o;
  o.use_tax = o.use_attr = false;
  const auto& m = DefaultAttributeMatrix();
  // bus vs motorcycle rows: Jaccard 1/6, ambiguous -> no edge unless compatible.
  auto bus = MakeAudit(C::kBus, 0.9, 0.9, {}, m.Row(C::kBus));
  auto moto = MakeAudit(C::kMotorcycle, 0.9, 0.9, {}, m.Row(C::kMotorcycle));
  EXPECT_EQ(Peaked({{C::kBus, bus}, {C::kMotorcycle, moto}}, o).Run(o).candidate_edges, 0);
  moto.confusions = std::vector<Confusion>{{C::kBus, 0.1}};
  LossOutput r = Peaked({{C::kBus, bus}, {C::kMotorcycle, moto}}, o).Run(o);
  EXPECT_EQ(r.positive_edges, 1);
  // Same class hypothesis is compatible too.
  moto.confusions = std::vector<Confusion>{};
  moto.cls = C::kBus;
  EXPECT_EQ(Peaked({{C::kBus, bus}, {C::kMotorcycle, moto}}, o).Run(o).positive_edges, 1);
}

TEST(VisaLossesHandTest, EmptyAttributeVectorIsNoGraphNode) {
  VisaOptions o;
  BoxTarget t = TargetFromAudit(C::kCar, MakeAudit(C::kCar, 0.9, 0.9, {}, Attrs({})), o);
  EXPECT_TRUE(t.attr);
  EXPECT_FALSE(t.graph);
}

// ---- Each switch changes exactly what it names.

TEST(VisaLossesSwitchTest, EachLossSwitchRemovesOnlyItsLoss) {
  VisaOptions all;
  Scenario s = MixedScenario(all);
  LossOutput full = s.Run(all);
  ASSERT_GT(full.tax_boxes, 0);
  ASSERT_GT(full.attr_boxes, 0);
  ASSERT_GT(full.positive_edges + full.negative_edges, 0);
  std::vector<LossOutput> single;
  for (int k = 0; k < 3; ++k) {
    VisaOptions o = all;
    o.use_tax = k == 0;
    o.use_attr = k == 1;
    o.use_graph = k == 2;
    single.push_back(s.Run(o));
  }
  EXPECT_DOUBLE_EQ(single[0].tax, full.tax);
  EXPECT_EQ(single[0].attr_boxes, 0);
  EXPECT_EQ(single[0].attr, 0);
  EXPECT_EQ(single[0].graph_nodes, 0);
  EXPECT_DOUBLE_EQ(single[1].attr, full.attr);
  EXPECT_EQ(single[1].tax_boxes, 0);
  EXPECT_DOUBLE_EQ(single[2].graph, full.graph);
  EXPECT_EQ(single[2].tax, 0);
  EXPECT_NEAR(single[0].total + single[1].total + single[2].total, full.total, 1e-15);
  // The gradient of the total is the sum of the three.
  for (size_t b = 0; b < s.boxes.size(); ++b) {
    for (size_t k = 0; k < s.logits[b].size(); ++k) {
      double sum = 0;
      for (const LossOutput& o : single) sum += o.grads[b].empty() ? 0 : o.grads[b][k];
      double f = full.grads[b].empty() ? 0 : full.grads[b][k];
      EXPECT_NEAR(sum, f, 1e-15);
    }
  }
}

TEST(VisaLossesSwitchTest, WithoutReliabilityWeightingEveryWeightIsOne) {
  VisaOptions o;
  Scenario s = MixedScenario(o);
  LossOutput full = s.Run(o);
  VisaOptions flat = o;
  flat.reliability_weighting = false;
  Scenario s2 = MixedScenario(flat);
  LossOutput r = s2.Run(flat);
  // Same boxes, same per-box terms; the means are now unweighted.
  EXPECT_EQ(r.tax_boxes, full.tax_boxes);
  EXPECT_EQ(r.attr_boxes, full.attr_boxes);
  EXPECT_EQ(r.positive_edges, full.positive_edges);
  EXPECT_EQ(r.negative_edges, full.negative_edges);
  double tax = 0, attr = 0;
  for (size_t b = 0; b < s.boxes.size(); ++b) {
    EXPECT_DOUBLE_EQ(r.boxes[b].tax_term, full.boxes[b].tax_term);
    EXPECT_DOUBLE_EQ(r.boxes[b].attr_term, full.boxes[b].attr_term);
    if (r.boxes[b].in_tax) tax += r.boxes[b].tax_term;
    if (r.boxes[b].in_attr) attr += r.boxes[b].attr_term;
  }
  EXPECT_NEAR(r.tax, tax / r.tax_boxes, 1e-12);
  EXPECT_NEAR(r.attr, attr / r.attr_boxes, 1e-12);
  EXPECT_DOUBLE_EQ(r.edge_weight, r.positive_edges + r.negative_edges);
  EXPECT_NE(r.tax, full.tax);
}

TEST(VisaLossesSwitchTest, WithoutReliabilityFilteringLowScoreAuditsJoin) {
  VisaOptions o;
  Scenario s = MixedScenario(o);
  LossOutput full = s.Run(o);
  EXPECT_FALSE(full.boxes[4].in_tax);  // q = 0.15
  EXPECT_TRUE(full.boxes[4].in_attr);
  EXPECT_FALSE(full.boxes[5].in_tax);  // r = 0.1
  EXPECT_FALSE(full.boxes[5].in_attr);
  EXPECT_FALSE(full.boxes[5].in_graph);
  VisaOptions nf = o;
  nf.reliability_filtering = false;
  LossOutput r = MixedScenario(nf).Run(nf);
  EXPECT_TRUE(r.boxes[4].in_tax);
  EXPECT_TRUE(r.boxes[5].in_tax);
  EXPECT_TRUE(r.boxes[5].in_attr);
  EXPECT_TRUE(r.boxes[5].in_graph);
  EXPECT_EQ(r.tax_boxes, full.tax_boxes + 2);
  EXPECT_EQ(r.attr_boxes, full.attr_boxes + 1);
  EXPECT_EQ(r.graph_nodes, full.graph_nodes + 1);
  for (int b = 0; b < 4; ++b) EXPECT_DOUBLE_EQ(r.boxes[b].tax_term, full.boxes[b].tax_term);
}

TEST(VisaLossesSwitchTest, BoxAndPairCapsKeepTheLowestPriorities) {
  VisaOptions o;
  o.max_instance_boxes = 2;
  o.max_graph_boxes = 3;
  LossOutput r = MixedScenario(o).Run(o);
  // Eligible for instance losses: boxes 0-4 (box 5 is unreliable); priorities 3,1,4,2,5.
  EXPECT_TRUE(r.boxes[1].in_tax && r.boxes[3].in_tax);
  EXPECT_FALSE(r.boxes[0].in_tax || r.boxes[2].in_tax || r.boxes[4].in_attr);
  EXPECT_EQ(r.tax_boxes, 2);
  EXPECT_EQ(r.graph_nodes, 3);  // boxes 1, 3, 0
  EXPECT_TRUE(r.boxes[0].in_graph && r.boxes[1].in_graph && r.boxes[3].in_graph);

  VisaOptions p;
  LossOutput all = MixedScenario(p).Run(p);
  ASSERT_GT(all.candidate_edges, 2);
  p.max_graph_pairs = 2;
  LossOutput capped = MixedScenario(p).Run(p);
  EXPECT_EQ(capped.candidate_edges, all.candidate_edges);
  EXPECT_EQ(capped.positive_edges + capped.negative_edges, 2);
  EXPECT_EQ(capped.tax, all.tax);  // only the graph changes
}

TEST(VisaLossesTest, RejectsBadLayouts) {
  VisaOptions o;
  Scenario s = MixedScenario(o);
  EXPECT_EQ(ComputeVisaLosses(s.boxes, 8, o, 0).status().code(), StatusCode::kInvalidArgument);
  o.object_channels[3] = 1;
  EXPECT_EQ(ComputeVisaLosses(s.boxes, 18, o, 0).status().code(), StatusCode::kInvalidArgument);
  VisaOptions ok;
  s.boxes[0].n_graph = s.boxes[0].n_inst + 1;
  EXPECT_EQ(ComputeVisaLosses(s.boxes, 18, ok, 0).status().code(), StatusCode::kInvalidArgument);
}

TEST(VisaLossesTest, NoBoxesNoLoss) {
  StatusOr<LossOutput> r = ComputeVisaLosses({}, 18, VisaOptions(), 0);
  ASSERT_TRUE(r.ok());
  EXPECT_EQ(r->total, 0);
  EXPECT_EQ(r->edge_weight, 0);
}

}  // namespace
}  // namespace visa::trainer

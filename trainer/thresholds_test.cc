// Every threshold and cap of the paper's trainer, on both sides of its line and at it. Where the
// paper leaves the line itself open, the test's name says which side the code takes:
// "Inclusive" means a value exactly at the threshold passes.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <vector>

#include "trainer/box_target.h"
#include "trainer/grid.h"
#include "trainer/grounding.h"
#include "trainer/test_util.h"
#include "trainer/visa_losses.h"

namespace visa::trainer {
namespace {

using testing::Attrs;
using testing::MakeAudit;
using A = Attribute;
using C = ObjectClass;

CanonicalAudit Audit(double q, double r) {
  return MakeAudit(C::kCar, q, r, {}, Attrs({A::kVehicleLike, A::kBoxShapedObject}));
}

TEST(ThresholdsTest, ConfidenceAtTauQPassesTheTaxonomyFilterInclusive) {
  VisaOptions o;
  ASSERT_DOUBLE_EQ(o.tau_q, 0.20);
  EXPECT_FALSE(TargetFromAudit(C::kCar, Audit(0.19999, 0.9), o).tax);
  EXPECT_TRUE(TargetFromAudit(C::kCar, Audit(0.20, 0.9), o).tax);
  EXPECT_TRUE(TargetFromAudit(C::kCar, Audit(0.20001, 0.9), o).tax);
  // q filters only the taxonomy term.
  EXPECT_TRUE(TargetFromAudit(C::kCar, Audit(0.19999, 0.9), o).attr);
  EXPECT_TRUE(TargetFromAudit(C::kCar, Audit(0.19999, 0.9), o).graph);
}

TEST(ThresholdsTest, ReliabilityAtTauRPassesEachTermInclusive) {
  VisaOptions o;
  ASSERT_DOUBLE_EQ(o.tau_r, 0.20);
  for (double r : {0.19999, 0.20, 0.20001}) {
    BoxTarget t = TargetFromAudit(C::kCar, Audit(0.9, r), o);
    const bool pass = r >= 0.20;
    EXPECT_EQ(t.tax, pass) << "taxonomy at r = " << r;
    EXPECT_EQ(t.attr, pass) << "attributes at r = " << r;
    EXPECT_EQ(t.graph, pass) << "graph at r = " << r;
  }
  // Without filtering, the low score joins every term.
  o.reliability_filtering = false;
  BoxTarget t = TargetFromAudit(C::kCar, Audit(0.1, 0.1), o);
  EXPECT_TRUE(t.tax && t.attr && t.graph);
}

TEST(ThresholdsTest, TaxonomyWeightFloorsTheConfidenceAtAQuarter) {
  VisaOptions o;
  ASSERT_DOUBLE_EQ(o.q_weight_floor, 0.25);
  // w = r max(q, 0.25): below the floor, at it, above it.
  EXPECT_DOUBLE_EQ(TargetFromAudit(C::kCar, Audit(0.20, 0.8), o).w_tax, 0.8 * 0.25);
  EXPECT_DOUBLE_EQ(TargetFromAudit(C::kCar, Audit(0.25, 0.8), o).w_tax, 0.8 * 0.25);
  EXPECT_DOUBLE_EQ(TargetFromAudit(C::kCar, Audit(0.30, 0.8), o).w_tax, 0.8 * 0.30);
  // The attribute and graph weights are r alone.
  EXPECT_DOUBLE_EQ(TargetFromAudit(C::kCar, Audit(0.20, 0.8), o).w_attr, 0.8);
  EXPECT_DOUBLE_EQ(TargetFromAudit(C::kCar, Audit(0.20, 0.8), o).r_graph, 0.8);
}

TEST(ThresholdsTest, AlphaMixesTheAnnotationAndTheTeacher) {
  // One box, two voxels of equal logits except the car channel: pbar known, so the taxonomy
  // term is -sum_c t_c log pbar_c with t = (1 - alpha) onehot(gt) + alpha s.
  VisaOptions o;
  o.use_attr = o.use_graph = false;
  CanonicalAudit a = MakeAudit(C::kTruck, 1.0, 1.0, {}, Attrs({A::kVehicleLike}));
  std::vector<double> z(2 * 18, 0.0);
  z[4] = z[18 + 4] = std::log(3.0);  // car channel: 3 / (17 + 3) = 0.15; others 0.05
  for (double alpha : {0.0, 0.2, 1.0}) {
    o.alpha = alpha;
    LossBox b;
    b.target = TargetFromAudit(C::kCar, a, o);
    b.logits = z.data();
    b.n_inst = b.n_graph = 2;
    StatusOr<LossOutput> r = ComputeVisaLosses(std::span<const LossBox>(&b, 1), 18, o, 0);
    ASSERT_TRUE(r.ok());
    const double expect = -(1 - alpha) * std::log(0.15) - alpha * std::log(0.05);
    EXPECT_NEAR(r->boxes[0].tax_term, expect, 1e-12) << "alpha " << alpha;
  }
}

// The Occ3D grid: voxel centres at x, y = 0.2 + 0.4 n and z = 0.4 n. A box of length `len`
// along x centred on the voxel centre (0.2, 0.2, 0) in a field of car labels.
GroundedBox GroundAlongX(double len, int min_voxels = 4) {
  const GridSpec& g = Occ3dGrid();
  std::vector<uint8_t> labels(g.VoxelCount(), static_cast<uint8_t>(OccupancyLabel(C::kCar)));
  VisaOptions o;
  o.min_voxels = min_voxels;
  OrientedBox box{{0.2, 0.2, 0.0}, {0.1, len, 0.1}, Eigen::Quaterniond::Identity()};
  return GroundBox(g, labels, box, C::kCar, o, 1);
}

TEST(ThresholdsTest, TheBoxIsEnlargedByFivePercentAndItsFacesAreInclusive) {
  // Enlarged half-length 1.05 len / 2 against the voxel centres 0.4 and 0.8 m away.
  const double at_08 = 2 * 0.8 / 1.05;  // the face exactly on the centres 0.8 m away
  EXPECT_EQ(GroundAlongX(at_08 * (1 - 1e-9)).matched, 3);  // centres at 0, +-0.4
  EXPECT_EQ(GroundAlongX(at_08 * (1 + 1e-9)).matched, 5);  // and +-0.8
  // Without the enlargement, a box of half-length 0.78 would not reach 0.8.
  EXPECT_EQ(GroundAlongX(1.56).matched, 5);
  VisaOptions o;
  EXPECT_DOUBLE_EQ(o.box_scale, 1.05);
}

TEST(ThresholdsTest, AtLeastFourMatchedVoxelsGroundABox) {
  VisaOptions o;
  ASSERT_EQ(o.min_voxels, 4);
  const GridSpec& g = Occ3dGrid();
  // A box covering 6 voxel centres along x; k of them carry the car label.
  for (int k : {3, 4, 5}) {
    std::vector<uint8_t> labels(g.VoxelCount(), kOccupancyFree);
    OrientedBox box{{0.4, 0.2, 0.0}, {0.1, 2.2, 0.1}, Eigen::Quaterniond::Identity()};
    int put = 0;
    for (int i = 0; i < g.dims.x() && put < k; ++i) {
      const double x = g.VoxelCenter(i, 0, 0).x();
      if (x > -0.7 && x < 1.5) labels[g.Flat(i, 100, 2)] = OccupancyLabel(C::kCar), ++put;
    }
    ASSERT_EQ(put, k);
    GroundedBox gb = GroundBox(g, labels, box, C::kCar, o, 1);
    EXPECT_EQ(gb.matched, k);
    EXPECT_EQ(gb.grounded, k >= 4) << k << " matched voxels";
  }
}

TEST(ThresholdsTest, VoxelCapsKeepAllUpToTheCapAndSampleAbove) {
  VisaOptions o;
  ASSERT_EQ(o.max_instance_voxels, 4096);
  ASSERT_EQ(o.max_graph_voxels, 2048);
  for (int n : {2047, 2048, 2049, 4095, 4096, 4097, 5000}) {
    std::vector<int64_t> v(n);
    for (int i = 0; i < n; ++i) v[i] = i;
    int n_inst = 0, n_graph = 0;
    SampleVoxels(&v, o, 9, &n_inst, &n_graph);
    EXPECT_EQ(n_inst, std::min(n, 4096)) << n;
    EXPECT_EQ(n_graph, std::min(n, 2048)) << n;
    // Sampled without replacement: no voxel twice.
    std::vector<int64_t> kept(v.begin(), v.begin() + n_inst);
    std::sort(kept.begin(), kept.end());
    EXPECT_EQ(std::adjacent_find(kept.begin(), kept.end()), kept.end()) << n;
  }
}

// N boxes of 3 voxels each with reliable audits: how many each loss takes.
LossOutput ManyBoxes(int n, const VisaOptions& o, std::vector<std::vector<double>>* logits) {
  std::vector<LossBox> boxes;
  logits->assign(n, std::vector<double>(3 * 18, 0.0));
  for (int i = 0; i < n; ++i) {
    (*logits)[i][i % 18] = 1;  // some variety
    LossBox b;
    b.target = TargetFromAudit(C::kCar, Audit(0.9, 0.9), o);
    b.logits = (*logits)[i].data();
    b.n_inst = b.n_graph = 3;
    b.priority = static_cast<uint64_t>(i);
    boxes.push_back(b);
  }
  StatusOr<LossOutput> r = ComputeVisaLosses(boxes, 18, o, 3);
  EXPECT_TRUE(r.ok());
  return r.ok() ? *r : LossOutput{};
}

TEST(ThresholdsTest, BoxCapsAreEightyInstanceAndSixtyGraphBoxes) {
  VisaOptions o;
  ASSERT_EQ(o.max_instance_boxes, 80);
  ASSERT_EQ(o.max_graph_boxes, 60);
  std::vector<std::vector<double>> logits;
  for (int n : {59, 60, 61, 79, 80, 81}) {
    LossOutput out = ManyBoxes(n, o, &logits);
    EXPECT_EQ(out.tax_boxes, std::min(n, 80)) << n;
    EXPECT_EQ(out.attr_boxes, std::min(n, 80)) << n;
    EXPECT_EQ(out.graph_nodes, std::min(n, 60)) << n;
  }
}

TEST(ThresholdsTest, AtMostFiveHundredTwelveGraphPairs) {
  VisaOptions o;
  ASSERT_EQ(o.max_graph_pairs, 512);
  std::vector<std::vector<double>> logits;
  // Identical attribute vectors: every pair is positive (Jaccard 1). 32 nodes: 496 pairs, all
  // kept; 33 nodes: 528 candidates, 512 kept.
  LossOutput a = ManyBoxes(32, o, &logits);
  EXPECT_EQ(a.candidate_edges, 496);
  EXPECT_EQ(a.positive_edges, 496);
  LossOutput b = ManyBoxes(33, o, &logits);
  EXPECT_EQ(b.candidate_edges, 528);
  EXPECT_EQ(b.positive_edges + b.negative_edges, 512);
}

TEST(ThresholdsTest, JaccardEdgesArePositiveFromHalfAndNegativeUpToFivePercentInclusive) {
  VisaOptions o;
  ASSERT_DOUBLE_EQ(o.jaccard_pos, 0.50);
  ASSERT_DOUBLE_EQ(o.jaccard_neg, 0.05);
  o.use_tax = o.use_attr = false;
  // Two boxes of different, incompatible classes (bus vs pedestrian, no confusions), with
  // attribute sets of a chosen Jaccard index.
  auto edge = [&](std::initializer_list<A> ua, std::initializer_list<A> ub) {
    std::vector<std::vector<double>> z(2, std::vector<double>(3 * 18, 0.0));
    LossBox boxes[2];
    boxes[0].target = TargetFromAudit(C::kBus, MakeAudit(C::kBus, 0.9, 0.9, {}, Attrs(ua)), o);
    boxes[1].target =
        TargetFromAudit(C::kPedestrian, MakeAudit(C::kPedestrian, 0.9, 0.9, {}, Attrs(ub)), o);
    for (int i = 0; i < 2; ++i) {
      boxes[i].logits = z[i].data();
      boxes[i].n_inst = boxes[i].n_graph = 3;
      boxes[i].priority = i;
    }
    StatusOr<LossOutput> r = ComputeVisaLosses(std::span<const LossBox>(boxes, 2), 18, o, 0);
    EXPECT_TRUE(r.ok());
    return std::make_pair(r->positive_edges, r->negative_edges);
  };
  // Jaccard 1/2 exactly: positive (inclusive).
  EXPECT_EQ(edge({A::kVehicleLike, A::kLargeVehicle}, {A::kVehicleLike}), std::make_pair(1, 0));
  // 1/3: neither.
  EXPECT_EQ(edge({A::kVehicleLike, A::kLargeVehicle}, {A::kVehicleLike, A::kLongBody}),
            std::make_pair(0, 0));
  // 0: negative (0 <= 0.05). With ten attributes the smallest Jaccard above 0 is 1/10, which
  // is above 0.05: neither.
  EXPECT_EQ(edge({A::kVehicleLike}, {A::kThinVerticalObject}), std::make_pair(0, 1));
  EXPECT_EQ(edge({A::kVehicleLike, A::kLargeVehicle, A::kLongBody, A::kBoxShapedObject,
                  A::kTwoWheeler, A::kVulnerableRoadUser, A::kTrafficControlObject,
                  A::kConstructionLikeObject, A::kStaticObstacle, A::kThinVerticalObject},
                 {A::kVehicleLike}),
            std::make_pair(0, 0));
}

// A negative edge between a predicted car and a predicted bus: their audits share no attribute
// (Jaccard 0, incompatible classes), while their predictions (most mass on one class) project
// near the car and bus rows of M, whose cosine is 2 / (sqrt 2 * 2) = 0.707.
LossOutput NegativeCarBus(const VisaOptions& o, std::vector<std::vector<double>>* z) {
  z->assign(2, std::vector<double>(3 * 18, 0.0));
  LossBox boxes[2];
  const C cls[2] = {C::kCar, C::kBus};
  boxes[0].target =
      TargetFromAudit(C::kCar, MakeAudit(C::kCar, 0.9, 0.9, {}, Attrs({A::kVehicleLike})), o);
  boxes[1].target = TargetFromAudit(
      C::kBus, MakeAudit(C::kBus, 0.9, 0.6, {}, Attrs({A::kTrafficControlObject})), o);
  for (int i = 0; i < 2; ++i) {
    for (int v = 0; v < 3; ++v) (*z)[i][v * 18 + OccupancyLabel(cls[i])] = 6;
    boxes[i].logits = (*z)[i].data();
    boxes[i].n_inst = boxes[i].n_graph = 3;
    boxes[i].priority = i;
  }
  StatusOr<LossOutput> r = ComputeVisaLosses(std::span<const LossBox>(boxes, 2), 18, o, 0);
  EXPECT_TRUE(r.ok());
  return r.ok() ? *r : LossOutput{};
}

bool AnyGradient(const LossOutput& out) {
  for (const std::vector<double>& g : out.grads) {
    for (double x : g) {
      if (x != 0) return true;
    }
  }
  return false;
}

// The hinge max(0, rho - margin): the paper does not say which side of the kink rho == margin
// is on; the loss is 0 there either way, and the code takes the flat side (no gradient).
TEST(ThresholdsTest, TheNegativeHingeStartsAboveTheMarginOfPointTwoExclusive) {
  VisaOptions o;
  ASSERT_DOUBLE_EQ(o.margin, 0.20);
  o.use_tax = o.use_attr = false;
  std::vector<std::vector<double>> z;
  LossOutput out = NegativeCarBus(o, &z);
  ASSERT_EQ(out.negative_edges, 1);
  ASSERT_EQ(out.positive_edges, 0);
  ASSERT_EQ(out.edges.size(), 1u);
  const double rho = out.edges[0].rho;
  EXPECT_NEAR(rho, 1 / std::sqrt(2.0), 0.05);
  // w = min(0.9, 0.6) = Z: the graph term is rho - 0.20 itself.
  EXPECT_NEAR(out.graph, rho - 0.20, 1e-12);
  EXPECT_TRUE(AnyGradient(out));
  // The margin moved onto rho: just below it the hinge is active, at it and above it flat.
  o.margin = std::nextafter(rho, 0.0);
  out = NegativeCarBus(o, &z);
  EXPECT_GT(out.graph, 0);
  EXPECT_TRUE(AnyGradient(out)) << "margin just below rho";
  o.margin = rho;
  out = NegativeCarBus(o, &z);
  EXPECT_EQ(out.graph, 0);
  EXPECT_FALSE(AnyGradient(out)) << "margin at rho";
  o.margin = std::nextafter(rho, 1.0);
  out = NegativeCarBus(o, &z);
  EXPECT_EQ(out.graph, 0);
  EXPECT_FALSE(AnyGradient(out)) << "margin just above rho";
}

}  // namespace
}  // namespace visa::trainer

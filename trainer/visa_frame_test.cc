#include "trainer/visa_frame.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <map>

#include "trainer/grounding.h"
#include "trainer/test_util.h"

namespace visa::trainer {
namespace {

using C = ObjectClass;
using testing::MakeAudit;
using testing::SmallGrid;
using World = testing::SmallWorld;

void Paint(World* w, Eigen::Vector3i lo, Eigen::Vector3i hi, int label) {
  for (int i = lo.x(); i <= hi.x(); ++i)
    for (int j = lo.y(); j <= hi.y(); ++j)
      for (int k = lo.z(); k <= hi.z(); ++k) w->labels[SmallGrid().Flat(i, j, k)] = label;
}

World MakeWorld() {
  World w;
  const GridSpec& g = SmallGrid();
  w.labels.assign(g.VoxelCount(), kOccupancyFree);
  w.logits = testing::RandomLogits(static_cast<int>(g.VoxelCount()), 18, 3, 1.5);
  w.frame.scene_token = "scene";
  w.frame.sample_token = "sample-2";
  w.frame.frame_index = 2;
  // Two overlapping trucks (a tractor and its trailer annotated as one class), a bus, a cone
  // without an audit, and a car with too few voxels.
  Paint(&w, {2, 2, 1}, {9, 6, 4}, OccupancyLabel(C::kTruck));
  Paint(&w, {12, 2, 1}, {17, 6, 4}, OccupancyLabel(C::kBus));
  Paint(&w, {3, 14, 1}, {4, 15, 3}, OccupancyLabel(C::kTrafficCone));
  Paint(&w, {15, 15, 2}, {15, 15, 3}, OccupancyLabel(C::kCar));
  auto box = [&](Eigen::Vector3d c, Eigen::Vector3d wlh) {
    return OrientedBox{c, wlh, Eigen::Quaterniond::Identity()};
  };
  w.frame.boxes = {
      {"truck-a", 0, C::kTruck, box({-2.75, -2.75, 0.5}, {2.5, 2.5, 2})},
      {"truck-b", 1, C::kTruck, box({-1.25, -2.75, 0.5}, {2.5, 2.5, 2})},
      {"bus", 2, C::kBus, box({2.5, -2.75, 0.5}, {2.5, 3, 2})},
      {"", 3, C::kTrafficCone, box({-3, 2.5, 0}, {1, 1, 1.5})},
      {"car", 4, C::kCar, box({2.75, 2.75, -0.5}, {1, 1, 1})},
  };
  const auto& m = DefaultAttributeMatrix();
  w.AddAudit("truck-a", MakeAudit(C::kTruck, 0.8, 0.9, {{C::kBus, 0.2}}, m.Row(C::kTruck)),
             "sample-0");
  w.AddAudit("truck-b", MakeAudit(C::kTrailer, 0.6, 0.7, {{C::kTruck, 0.4}}, m.Row(C::kTrailer)),
             "sample-2");
  w.AddAudit("bus", MakeAudit(C::kBus, 0.9, 0.8, {}, m.Row(C::kBus)), "sample-1");
  w.AddAudit("car", MakeAudit(C::kCar, 0.9, 0.8, {}, m.Row(C::kCar)), "sample-2");
  return w;
}

TEST(VisaFrameTest, GroundsMatchesAndReports) {
  World w = MakeWorld();
  StatusOr<FrameResult> r = w.Run(VisaOptions());
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  ASSERT_EQ(r->boxes.size(), 5u);
  EXPECT_EQ(r->boxes[3].audit_key, "scene/2/3");
  EXPECT_FALSE(r->boxes[3].audited);
  EXPECT_TRUE(r->boxes[4].audited);
  EXPECT_EQ(r->boxes[4].matched, 2);  // fewer than 4: not supervised
  EXPECT_FALSE(r->boxes[4].loss.in_tax);
  EXPECT_EQ(r->losses.tax_boxes, 3);
  EXPECT_EQ(r->losses.graph_nodes, 3);
  EXPECT_GT(r->losses.total, 0);
  // The two trucks share voxels: the gradient lists each voxel once.
  std::vector<int64_t> sorted = r->grad.voxels;
  std::sort(sorted.begin(), sorted.end());
  EXPECT_EQ(std::adjacent_find(sorted.begin(), sorted.end()), sorted.end());
  int sum = r->boxes[0].n_inst + r->boxes[1].n_inst + r->boxes[2].n_inst;
  EXPECT_LT(static_cast<int>(r->grad.voxels.size()), sum);
  for (int64_t v : r->grad.voxels) EXPECT_NE(w.labels[v], kOccupancyFree);
}

TEST(VisaFrameTest, SparseGradientMatchesFiniteDifferencesOnDenseLogits) {
  World w = MakeWorld();
  VisaOptions o;
  o.lambda_tax = o.lambda_attr = o.lambda_graph = 1;
  StatusOr<FrameResult> base = w.Run(o);
  ASSERT_TRUE(base.ok());
  const FrameResult& r = *base;
  double max_rel = 0;
  int checked = 0;
  for (size_t n = 0; n < r.grad.voxels.size(); n += 3) {
    for (int c = 0; c < 18; c += 2) {
      double* z = &w.logits[r.grad.voxels[n] * 18 + c];
      // Fourth-order central difference (h = 1e-3): truncation and rounding near 1e-12.
      const double keep = *z, h = 1e-3;
      auto at = [&](double d) {
        *z = keep + d;
        return w.Run(o)->losses.total;
      };
      double fd = (8 * (at(h) - at(-h)) - (at(2 * h) - at(-2 * h))) / (12 * h);
      *z = keep;
      if (std::abs(fd) > 1e-8) {
        max_rel = std::max(max_rel, std::abs(r.grad.Row(n)[c] - fd) / std::abs(fd));
        ++checked;
      }
    }
  }
  EXPECT_GT(checked, 100);
  EXPECT_LE(max_rel, 1e-4);
  // An untouched voxel has no gradient.
  int64_t far = SmallGrid().Flat(10, 18, 6);
  ASSERT_EQ(std::find(r.grad.voxels.begin(), r.grad.voxels.end(), far), r.grad.voxels.end());
  double& z = w.logits[far * 18 + 4];
  z += 1;
  EXPECT_EQ(w.Run(o)->losses.total, r.losses.total);
}

TEST(VisaFrameTest, ChannelsFirstLayoutGivesTheSameResult) {
  World w = MakeWorld();
  const int64_t nv = SmallGrid().VoxelCount();
  std::vector<float> first(nv * 18);
  for (int64_t v = 0; v < nv; ++v)
    for (int c = 0; c < 18; ++c) first[c * nv + v] = static_cast<float>(w.logits[v * 18 + c]);
  for (double& x : w.logits) x = static_cast<float>(x);  // same values as the float copy
  VisaOptions o;
  StatusOr<FrameResult> a = w.Run(o);
  StatusOr<FrameResult> b =
      ComputeVisaFrame(w.frame, SmallGrid(), w.labels,
                       LogitsView::ChannelsFirst(first.data(), nv, 18), w.Lookup(), o);
  ASSERT_TRUE(a.ok() && b.ok());
  EXPECT_EQ(a->losses.total, b->losses.total);
  EXPECT_EQ(a->grad.values, b->grad.values);
}

TEST(VisaFrameTest, ANonFiniteLogitFailsTheFrameOnlyWhereALossReadsIt) {
  World w = MakeWorld();
  VisaOptions o;
  o.max_instance_boxes = 1;
  o.max_graph_boxes = 1;
  StatusOr<FrameResult> base = w.Run(o);
  ASSERT_TRUE(base.ok()) << base.status().message();
  // A grounded box the caps left out: its logits are gathered, but no loss reads them.
  int capped = -1;
  for (size_t b = 0; b < base->boxes.size(); ++b) {
    const FrameBoxReport& r = base->boxes[b];
    if (r.n_inst > 0 && !r.loss.in_tax && !r.loss.in_attr && !r.loss.in_graph) capped = b;
  }
  ASSERT_GE(capped, 0);
  const FrameBox& fb = w.frame.boxes[capped];
  GroundedBox g = GroundBox(SmallGrid(), w.labels, fb.box, fb.cls, o, 0);
  std::vector<bool> read(SmallGrid().VoxelCount());
  for (int64_t v : base->grad.voxels) read[v] = true;
  int64_t unread = -1;
  for (int64_t v : g.voxels) {
    if (!read[v]) unread = v;
  }
  ASSERT_GE(unread, 0);
  w.logits[unread * 18 + 5] = std::nan("");
  StatusOr<FrameResult> same = w.Run(o);
  ASSERT_TRUE(same.ok()) << same.status().message();
  EXPECT_EQ(same->losses.total, base->losses.total);
  EXPECT_EQ(same->grad.values, base->grad.values);

  const int64_t v = base->grad.voxels[base->grad.voxels.size() / 2];
  w.logits[v * 18 + 7] = -std::numeric_limits<double>::infinity();
  StatusOr<FrameResult> bad = w.Run(o);
  ASSERT_FALSE(bad.ok());
  EXPECT_EQ(bad.status().code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(bad.status().message(),
            "logit of voxel " + std::to_string(v) + ", class 7 is not finite");
}

TEST(VisaFrameTest, WithoutGradientValuesTheVoxelsAndLossesStayTheSame) {
  World w = MakeWorld();
  VisaOptions o;
  StatusOr<FrameResult> full = w.Run(o);
  StatusOr<FrameResult> voxels_only =
      ComputeVisaFrame(w.frame, SmallGrid(), w.labels,
                       LogitsView::ChannelsLast(w.logits.data(), SmallGrid().VoxelCount(), 18),
                       w.Lookup(), o, nullptr, /*gradient_values=*/false);
  ASSERT_TRUE(full.ok() && voxels_only.ok());
  ASSERT_FALSE(full->grad.voxels.empty());
  EXPECT_EQ(voxels_only->grad.voxels, full->grad.voxels);
  EXPECT_TRUE(voxels_only->grad.values.empty());
  EXPECT_EQ(voxels_only->losses.total, full->losses.total);
}

// A view of rows for some voxels only (LogitsView::Rows): the same frame as the dense view when
// every touched voxel has its row, in any order.
TEST(VisaFrameTest, RowsViewGivesTheDenseResult) {
  World w = MakeWorld();
  VisaOptions o;
  StatusOr<FrameResult> dense = w.Run(o);
  ASSERT_TRUE(dense.ok());
  std::vector<int64_t> given = dense->grad.voxels;
  std::reverse(given.begin(), given.end());
  std::vector<int32_t> row_of(SmallGrid().VoxelCount(), -1);
  std::vector<double> rows;
  for (size_t n = 0; n < given.size(); ++n) {
    row_of[given[n]] = static_cast<int32_t>(n);
    rows.insert(rows.end(), w.logits.begin() + given[n] * 18,
                w.logits.begin() + given[n] * 18 + 18);
  }
  StatusOr<FrameResult> r = ComputeVisaFrame(
      w.frame, SmallGrid(), w.labels,
      LogitsView::Rows(rows.data(), row_of.data(), SmallGrid().VoxelCount(), 18), w.Lookup(), o);
  ASSERT_TRUE(r.ok());
  EXPECT_EQ(r->losses.total, dense->losses.total);
  EXPECT_EQ(r->grad.voxels, dense->grad.voxels);
  EXPECT_EQ(r->grad.values, dense->grad.values);
  const LogitsView v = LogitsView::Rows(rows.data(), row_of.data(), SmallGrid().VoxelCount(), 18);
  EXPECT_EQ(v.At(given[0], 5), w.logits[given[0] * 18 + 5]);
  const int64_t none = std::find(row_of.begin(), row_of.end(), -1) - row_of.begin();
  EXPECT_EQ(v.At(none, 5), 0.0);  // a voxel without a row reads as zeros
}

TEST(VisaFrameTest, GroundingSwitches) {
  World w = MakeWorld();
  VisaOptions o;
  FrameResult full = *w.Run(o);
  // Without track broadcast only the audits of this frame's crops apply (truck-b, car).
  o.track_broadcast = false;
  FrameResult nb = *w.Run(o);
  EXPECT_FALSE(nb.boxes[0].audited);
  EXPECT_TRUE(nb.boxes[1].audited);
  EXPECT_FALSE(nb.boxes[2].audited);
  EXPECT_EQ(nb.losses.tax_boxes, 1);
  EXPECT_EQ(nb.boxes[1].matched, full.boxes[1].matched);
  // Without the label filter the boxes take the free voxels inside them too.
  o = VisaOptions();
  o.label_filter = LabelFilter::kNone;
  FrameResult nf = *w.Run(o);
  for (int b : {0, 1, 2}) EXPECT_GT(nf.boxes[b].matched, full.boxes[b].matched);
  EXPECT_EQ(nf.losses.tax_boxes, 4);  // the car box now has enough voxels
  // Jittered boxes move the matched sets, deterministically.
  o = VisaOptions();
  o.jitter_boxes = true;
  o.jitter_translation_m = 0.5;
  FrameResult j1 = *w.Run(o), j2 = *w.Run(o);
  EXPECT_EQ(j1.losses.total, j2.losses.total);
  bool changed = false;
  for (int b : {0, 1, 2}) changed |= j1.boxes[b].matched != full.boxes[b].matched;
  EXPECT_TRUE(changed);
  EXPECT_EQ(j1.boxes[0].audited, full.boxes[0].audited);
}

TEST(VisaFrameTest, PriorsReplaceTheAudits) {
  World w = MakeWorld();
  VisaOptions o;
  o.prior = Prior::kGtClassAttributes;
  FrameResult r = *w.Run(o);
  EXPECT_TRUE(r.boxes[3].audited);  // the cone had no audit; the prior needs none
  EXPECT_EQ(r.losses.tax_boxes, 4);
  EXPECT_EQ(r.boxes[1].target.vlm_class, C::kTruck);  // not the audit's "trailer"
  o.prior = Prior::kRandomConfusion;
  FrameResult a = *w.Run(o);
  o.seed = 99;
  FrameResult b = *w.Run(o);
  EXPECT_NE(a.losses.tax, b.losses.tax);
}

// A reliability of 50 multiplied the loss 55-fold, 1e308 made it infinite with a NaN gradient:
// an audit outside its documented ranges fails the frame, naming the audit and the field.
TEST(VisaFrameTest, AnAuditOutsideItsRangesFailsTheFrameNamingIt) {
  for (auto [reliability, confidence] : {std::pair{50.0, 0.9}, {1e308, 0.9}, {0.8, -0.5}}) {
    World w = MakeWorld();
    w.bank["bus"].audit.reliability = reliability;
    w.bank["bus"].audit.confidence = confidence;
    StatusOr<FrameResult> r = w.Run(VisaOptions());
    ASSERT_FALSE(r.ok()) << reliability;
    EXPECT_EQ(r.status().code(), StatusCode::kInvalidArgument);
    const std::string& m = r.status().message();
    EXPECT_EQ(m.rfind("audit 'bus' (box 2 of frame 2): ", 0), 0u) << m;
    EXPECT_NE(m.find(reliability > 1 ? "visual_reliability" : "class_confidence"),
              std::string::npos)
        << m;
    EXPECT_NE(m.find("outside [0, 1]"), std::string::npos) << m;
  }
}

TEST(VisaFrameTest, RejectsMismatchedInputs) {
  World w = MakeWorld();
  w.labels.pop_back();
  EXPECT_EQ(w.Run(VisaOptions()).status().code(), StatusCode::kInvalidArgument);
  World v = MakeWorld();
  StatusOr<FrameResult> r =
      ComputeVisaFrame(v.frame, SmallGrid(), v.labels,
                       LogitsView::ChannelsLast(v.logits.data(), 100, 18), v.Lookup(), {});
  EXPECT_EQ(r.status().code(), StatusCode::kInvalidArgument);
}

}  // namespace
}  // namespace visa::trainer

#include "python/gathered_frame.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <map>

#include "python/py_audit_source.h"
#include "trainer/test_util.h"

namespace visa::python {
namespace {

using trainer::FrameResult;
using trainer::GridSpec;
using trainer::LogitsView;
using trainer::VisaOptions;
using trainer::testing::Attrs;
using trainer::testing::MakeAudit;

const GridSpec& SmallGrid() {
  static const GridSpec g{
      "small", {20, 20, 8}, {-5, -5, -2}, {0.5, 0.5, 0.5}, trainer::OccupancyFrame::kEgo};
  return g;
}

struct World {
  trainer::Frame frame;
  std::vector<uint8_t> labels;
  std::vector<double> logits;  // channels last
  std::unique_ptr<PyAuditSource> audits;
};

World MakeWorld() {
  World w;
  const GridSpec& g = SmallGrid();
  w.labels.assign(g.VoxelCount(), 17);
  w.logits = trainer::testing::RandomLogits(static_cast<int>(g.VoxelCount()), 18, 5, 1.5);
  w.frame.scene_token = "scene";
  w.frame.sample_token = "sample";
  w.frame.frame_index = 0;
  std::vector<AuditRecord> records;
  const struct {
    const char* token;
    ObjectClass cls;
    double x, y;
  } boxes[] = {{"bus", ObjectClass::kBus, -2, -2},
               {"car", ObjectClass::kCar, 2, 2},
               {"ped", ObjectClass::kPedestrian, 2, -2}};
  int index = 0;
  for (const auto& b : boxes) {
    trainer::FrameBox fb;
    fb.instance_token = b.token;
    fb.box_index = index++;
    fb.cls = b.cls;
    fb.box.center = Eigen::Vector3d(b.x, b.y, 0);
    fb.box.size = Eigen::Vector3d(2, 2, 2);
    w.frame.boxes.push_back(fb);
    for (int i = 0; i < 20; ++i)
      for (int j = 0; j < 20; ++j)
        for (int k = 0; k < 8; ++k) {
          Eigen::Vector3d c = g.VoxelCenter(i, j, k);
          if (fb.box.Contains(c)) w.labels[g.Flat(i, j, k)] = 1 + static_cast<int>(b.cls);
        }
    AuditRecord r;
    r.crop.audit_key = b.token;
    r.crop.sample_token = "sample";
    r.status = AuditStatus::kValid;
    r.audit = MakeAudit(b.cls, 0.8, 0.7, {}, Attrs({Attribute::kVehicleLike}));
    records.push_back(r);
  }
  w.audits = PyAuditSource::FromRecords(records);
  std::vector<std::string> keys = {"bus", "car", "ped"};
  EXPECT_TRUE(w.audits->Fetch(keys).ok());
  return w;
}

TEST(GatheredFrame, TwoPassesGiveTheDensePathExactly) {
  World w = MakeWorld();
  VisaOptions o;
  o.seed = 9;
  o.max_instance_voxels = 20;  // exercise the sampling
  o.max_graph_voxels = 8;
  LogitsView dense = LogitsView::ChannelsLast(w.logits.data(), SmallGrid().VoxelCount(), 18);
  StatusOr<FrameResult> want =
      trainer::ComputeVisaFrame(w.frame, SmallGrid(), w.labels, dense, w.audits->Lookup(), o);
  ASSERT_TRUE(want.ok()) << want.status().message();
  ASSERT_GT(want->grad.voxels.size(), 20u);

  StatusOr<std::vector<int64_t>> touched =
      TouchedVoxels(w.frame, SmallGrid(), w.labels, 18, w.audits->Lookup(), o);
  ASSERT_TRUE(touched.ok());
  EXPECT_EQ(*touched, want->grad.voxels);
  std::vector<double> rows;
  for (int64_t v : *touched) rows.insert(rows.end(), &w.logits[v * 18], &w.logits[v * 18 + 18]);
  // Twice: the per-thread buffer keeps the first call's rows, which must not matter.
  for (int pass = 0; pass < 2; ++pass) {
    StatusOr<FrameResult> got = FrameFromRows(w.frame, SmallGrid(), w.labels, *touched, rows.data(),
                                              18, w.audits->Lookup(), o);
    ASSERT_TRUE(got.ok()) << got.status().message();
    EXPECT_EQ(got->losses.total, want->losses.total);
    EXPECT_GT(got->losses.tax, 0);
    EXPECT_EQ(got->grad.voxels, want->grad.voxels);
    EXPECT_EQ(got->grad.values, want->grad.values);
  }
}

TEST(GatheredFrame, MissingRowsBadVoxelsAndNonFiniteLogitsAreErrors) {
  World w = MakeWorld();
  VisaOptions o;
  StatusOr<std::vector<int64_t>> touched =
      TouchedVoxels(w.frame, SmallGrid(), w.labels, 18, w.audits->Lookup(), o);
  ASSERT_TRUE(touched.ok());
  std::vector<int64_t> v = *touched;
  std::vector<double> rows(v.size() * 18, 0.5);

  std::vector<int64_t> fewer(v.begin() + 1, v.end());
  StatusOr<FrameResult> r =
      FrameFromRows(w.frame, SmallGrid(), w.labels, fewer, rows.data(), 18, w.audits->Lookup(), o);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("not given"), std::string::npos) << r.status().message();

  std::vector<int64_t> outside = v;
  outside[0] = SmallGrid().VoxelCount();
  r = FrameFromRows(w.frame, SmallGrid(), w.labels, outside, rows.data(), 18, w.audits->Lookup(),
                    o);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("outside the small grid"), std::string::npos);

  rows[7] = std::nan("");
  r = FrameFromRows(w.frame, SmallGrid(), w.labels, v, rows.data(), 18, w.audits->Lookup(), o);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("not finite"), std::string::npos);
  EXPECT_EQ(r.status().code(), StatusCode::kInvalidArgument);
}

TEST(GatheredFrame, OnePassOnStridedLogitsGivesTheTwoPassesExactly) {
  World w = MakeWorld();
  VisaOptions o;
  o.seed = 4;
  o.max_instance_voxels = 20;
  o.max_graph_voxels = 8;
  const int64_t n_vox = SmallGrid().VoxelCount();
  StatusOr<std::vector<int64_t>> touched =
      TouchedVoxels(w.frame, SmallGrid(), w.labels, 18, w.audits->Lookup(), o);
  ASSERT_TRUE(touched.ok());
  std::vector<double> rows;
  for (int64_t v : *touched) rows.insert(rows.end(), &w.logits[v * 18], &w.logits[v * 18 + 18]);
  StatusOr<FrameResult> want = FrameFromRows(w.frame, SmallGrid(), w.labels, *touched, rows.data(),
                                             18, w.audits->Lookup(), o);
  ASSERT_TRUE(want.ok()) << want.status().message();
  // Channels first, as float: the layout and dtype of a PyTorch CPU tensor (C, X, Y, Z), read
  // through its strides; float to double is exact, so the values must match bit for bit.
  std::vector<float> first(18 * n_vox);
  for (int64_t v = 0; v < n_vox; ++v)
    for (int c = 0; c < 18; ++c) first[c * n_vox + v] = static_cast<float>(w.logits[v * 18 + c]);
  std::vector<double> rows_f;
  for (int64_t v : *touched)
    for (int c = 0; c < 18; ++c) rows_f.push_back(first[c * n_vox + v]);
  want = FrameFromRows(w.frame, SmallGrid(), w.labels, *touched, rows_f.data(), 18,
                       w.audits->Lookup(), o);
  ASSERT_TRUE(want.ok());
  StatusOr<FrameResult> got = trainer::ComputeVisaFrame(
      w.frame, SmallGrid(), w.labels, LogitsView::ChannelsFirst(first.data(), n_vox, 18),
      w.audits->Lookup(), o);
  ASSERT_TRUE(got.ok()) << got.status().message();
  EXPECT_EQ(got->losses.total, want->losses.total);
  EXPECT_GT(got->losses.tax, 0);
  EXPECT_EQ(got->grad.voxels, want->grad.voxels);
  EXPECT_EQ(got->grad.values, want->grad.values);

  // A non-finite logit the losses read fails the frame; one they do not read does not.
  const int64_t read = (*touched)[touched->size() / 2];
  std::vector<bool> is_touched(n_vox);
  for (int64_t v : *touched) is_touched[v] = true;
  int64_t unread = 0;
  while (is_touched[unread]) ++unread;
  first[5 * n_vox + unread] = std::nanf("");
  EXPECT_TRUE(trainer::ComputeVisaFrame(w.frame, SmallGrid(), w.labels,
                                        LogitsView::ChannelsFirst(first.data(), n_vox, 18),
                                        w.audits->Lookup(), o)
                  .ok());
  first[3 * n_vox + read] = std::numeric_limits<float>::infinity();
  got = trainer::ComputeVisaFrame(w.frame, SmallGrid(), w.labels,
                                  LogitsView::ChannelsFirst(first.data(), n_vox, 18),
                                  w.audits->Lookup(), o);
  ASSERT_FALSE(got.ok());
  EXPECT_EQ(got.status().code(), StatusCode::kInvalidArgument);
  EXPECT_NE(got.status().message().find("logit of voxel " + std::to_string(read) +
                                        ", class 3 is not finite"),
            std::string::npos)
      << got.status().message();
}

TEST(PyAuditSource, RecordsAreFetchedAndTheBankLessPriorNeedsEveryRecord) {
  World w = MakeWorld();
  EXPECT_NE(w.audits->Lookup()("car"), nullptr);
  EXPECT_EQ(w.audits->Lookup()("truck"), nullptr);
  StatusOr<std::vector<AuditRecord>> all = w.audits->AllRecords();
  ASSERT_TRUE(all.ok());
  EXPECT_EQ(all->size(), 3u);
  EXPECT_EQ(PyAuditSource::FromBank("/nonexistent/bank").status().code(), StatusCode::kNotFound);
}

}  // namespace
}  // namespace visa::python

#include "trainer/forecast.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>

#include "nuscenes/reader.h"
#include "sim/npy_writer.h"
#include "sim/nuscenes_tables.h"
#include "tests/tooling/counting_job.h"
#include "trainer/eval_driver.h"
#include "trainer/eval_inputs.h"
#include "trainer/rollout_scorer.h"

namespace visa::trainer {
namespace {

namespace fs = std::filesystem;

// Scene A of five key frames, scene B of two; every frame labelled (Occ3D layout).
struct TwoScenes {
  fs::path root;
  std::unique_ptr<nuscenes::Dataset> ds;
  std::vector<std::string> a, b;  // sample tokens
  std::map<fs::path, int> sample_of;

  TwoScenes() {
    root = fs::temp_directory_path() / ("visa_forecast_" + std::to_string(getpid()));
    fs::remove_all(root);
    sim::TablesBuilder t(5);
    t.SetRig(sim::RealCameraRig(), sim::RealLidarPose());
    std::string sa = t.AddScene("scene-0001"), sb = t.AddScene("scene-0002");
    nuscenes::Pose pose;
    for (int i = 0; i < 5; ++i) a.push_back(t.AddSample(sa, 1000000 + 500000 * i, pose));
    for (int i = 0; i < 2; ++i) b.push_back(t.AddSample(sb, 9000000 + 500000 * i, pose));
    EXPECT_TRUE(t.Write(root.string(), "v1.0-mini").ok());
    auto loaded = nuscenes::LoadDataset({root.string(), "v1.0-mini"});
    EXPECT_TRUE(loaded.ok()) << loaded.status().ToString();
    ds = std::move(loaded).value();
    std::vector<fs::path> gts;
    for (const std::string& s : a) gts.push_back(fs::path("scene-0001") / s / "labels.npz");
    for (const std::string& s : b) gts.push_back(fs::path("scene-0002") / s / "labels.npz");
    sample_of = SamplesOfGroundTruth(*ds, gts, /*occ3d=*/true);
  }
  ~TwoScenes() { fs::remove_all(root); }
  fs::path Rel(const std::string& scene, const std::string& token) const {
    return fs::path(scene) / token / "labels.npz";
  }
};

TEST(ForecastTest, EveryHorizonScoresTheSameStartFrames) {
  TwoScenes w;
  ASSERT_EQ(w.sample_of.size(), 7u);
  ForecastPlan plan = PlanForecast(*w.ds, w.sample_of, {2, 1, 2});
  EXPECT_EQ(plan.horizons, (std::vector<int>{1, 2}));
  EXPECT_EQ(plan.candidates, 7);
  // a0, a1, a2 reach t+2 in their scene; a3, a4 and both of B do not, at either horizon.
  ASSERT_EQ(plan.windows.size(), 3u);
  EXPECT_EQ(plan.skipped_end, 4);
  EXPECT_EQ(plan.skipped_no_label, 0);
  EXPECT_EQ(plan.windows[0].targets,
            (std::vector<fs::path>{w.Rel("scene-0001", w.a[1]), w.Rel("scene-0001", w.a[2])}));
  EXPECT_EQ(plan.windows[2].targets[1], w.Rel("scene-0001", w.a[4]));

  // Without a label at a3, the windows of a1 and a2 leave both horizons.
  std::map<fs::path, int> partial = w.sample_of;
  partial.erase(w.Rel("scene-0001", w.a[3]));
  ForecastPlan p2 = PlanForecast(*w.ds, partial, {1, 2});
  ASSERT_EQ(p2.windows.size(), 1u);
  EXPECT_EQ(p2.skipped_no_label, 2);
  EXPECT_EQ(p2.skipped_end, 3);  // a4, b0, b1
}

TEST(ForecastTest, PredictionsUnderTheHorizonDirectoryAndTheirScores) {
  TwoScenes w;
  const fs::path gt = w.root / "gt", pred = w.root / "pred";
  const std::vector<int64_t> shape = {200, 200, 16};
  // Every label: car at voxel 0, the rest free; the forecasts for +1 copy it, those for +2 miss
  // the car of a4 (free there): car IoU at +2 = 2 / 3.
  std::vector<uint8_t> sem(640000, 17), ones(640000, 1);
  sem[0] = 4;
  std::vector<uint8_t> missed(640000, 17);
  auto write = [&](const fs::path& p, const std::vector<uint8_t>& s) {
    fs::create_directories(p.parent_path());
    ASSERT_TRUE(sim::WriteNpz(p.string(),
                              {{"semantics", sim::NpyBytes("|u1", shape, s.data(), s.size())},
                               {"mask_lidar", sim::NpyBytes("|u1", shape, ones.data(), 640000)},
                               {"mask_camera", sim::NpyBytes("|u1", shape, ones.data(), 640000)}})
                    .ok());
  };
  for (const auto& [rel, s] : w.sample_of) write(gt / rel, sem);
  ForecastPlan plan = PlanForecast(*w.ds, w.sample_of, {1, 2});
  for (const ForecastWindow& win : plan.windows) {
    write(pred / "1" / win.targets[0], sem);
    write(pred / "2" / win.targets[1],
          win.targets[1] == w.Rel("scene-0001", w.a[4]) ? missed : sem);
  }
  // A missing forecast is named, or with allow_missing drops its window from both horizons.
  ForecastPlan gap = plan;
  fs::rename(pred / "2" / plan.windows[0].targets[1], w.root / "moved.npz");
  Status s = FindForecastPredictions(gap, pred, false);
  ASSERT_EQ(s.code(), StatusCode::kInvalidArgument);
  EXPECT_NE(s.message().find((pred / "2" / plan.windows[0].targets[1]).string()), std::string::npos)
      << s.message();
  ASSERT_TRUE(FindForecastPredictions(gap, pred, true).ok());
  EXPECT_EQ(gap.windows.size(), 2u);
  EXPECT_EQ(gap.skipped_no_prediction, 1);
  fs::rename(w.root / "moved.npz", pred / "2" / plan.windows[0].targets[1]);

  ASSERT_TRUE(FindForecastPredictions(plan, pred, false).ok());
  EvalSpec spec = SpecFor(Protocol::kOcc3d);
  visa::testing::CountingJob job;
  auto r = EvaluateForecast(plan, gt, spec, Occ3dGrid(), &job);
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  EXPECT_FALSE(r->interrupted);
  EXPECT_EQ(job.total(), 3);  // one unit per window, every window done
  EXPECT_EQ(job.done(), 3);
  ASSERT_EQ(r->horizons.size(), 2u);
  EXPECT_EQ(r->horizons[0].metrics.frames, 3);
  EXPECT_EQ(r->horizons[1].metrics.frames, 3);
  EXPECT_EQ(r->horizons[1].skipped_end, 4);
  EXPECT_NEAR(r->horizons[0].metrics.all.class_iou[4], 100.0, 1e-12);
  EXPECT_NEAR(r->horizons[1].metrics.all.class_iou[4], 100.0 * 2 / 3, 1e-12);
  EXPECT_NEAR(r->horizons[1].metrics.all.iou, 100.0 * 2 / 3, 1e-12);
  EXPECT_FALSE(OccWorldSummary(r->horizons).has_value());  // needs 2, 4 and 6

  // A stop request before the first window: nothing scored, and said so.
  visa::testing::CountingJob stop_at_once(/*stop_at_poll=*/1);
  auto stopped = EvaluateForecast(plan, gt, spec, Occ3dGrid(), &stop_at_once);
  ASSERT_TRUE(stopped.ok()) << stopped.status().ToString();
  EXPECT_TRUE(stopped->interrupted);
  ASSERT_EQ(stopped->horizons.size(), 2u);
  EXPECT_EQ(stopped->horizons[0].metrics.frames, 0);
  EXPECT_EQ(stop_at_once.done(), 0);
}

TEST(ForecastTest, OccWorldSummaryIsTheMeanOfOneTwoAndThreeSeconds) {
  std::vector<HorizonMetrics> hs;
  for (int k = 1; k <= 6; ++k) {
    HorizonMetrics h;
    h.horizon = k;
    h.metrics.frames = 1;
    h.metrics.all.iou = 10.0 * k;
    h.metrics.all.miou = k;
    hs.push_back(h);
  }
  std::optional<ForecastSummary> s = OccWorldSummary(hs);
  ASSERT_TRUE(s.has_value());
  EXPECT_DOUBLE_EQ(s->iou, (20.0 + 40 + 60) / 3);  // eval_metric_stp3.py:313
  EXPECT_DOUBLE_EQ(s->miou, (2.0 + 4 + 6) / 3);    // eval_metric_stp3.py:314
  hs[3].metrics.frames = 0;                        // 2 s scored on no frame
  EXPECT_FALSE(OccWorldSummary(hs).has_value());
}

TEST(ForecastTest, TheRolloutCountsItsSkipsPerHorizonAndKeepsEmptyHorizons) {
  TwoScenes w;
  const fs::path gt = w.root / "gt";
  const std::vector<int64_t> shape = {200, 200, 16};
  std::vector<uint8_t> sem(640000, 17), ones(640000, 1);
  sem[Occ3dGrid().Flat(100, 100, 4)] = 4;  // a car voxel near the ego, which never moves
  for (const auto& [rel, s] : w.sample_of) {
    fs::create_directories((gt / rel).parent_path());
    ASSERT_TRUE(sim::WriteNpz((gt / rel).string(),
                              {{"semantics", sim::NpyBytes("|u1", shape, sem.data(), 640000)},
                               {"mask_lidar", sim::NpyBytes("|u1", shape, ones.data(), 640000)},
                               {"mask_camera", sim::NpyBytes("|u1", shape, ones.data(), 640000)}})
                    .ok());
  }
  RolloutScorer r(*w.ds, w.sample_of, {1, 6}, SpecFor(Protocol::kOccWorld), Occ3dGrid(), gt);
  for (const auto& [rel, s] : w.sample_of) ASSERT_TRUE(r.Add(s, sem).ok());
  std::vector<HorizonMetrics> hs = r.Result();
  ASSERT_EQ(hs.size(), 2u);
  EXPECT_EQ(hs[0].metrics.frames, 5);  // a0..a3 and b0
  EXPECT_EQ(hs[0].skipped_end, 2);
  EXPECT_NEAR(hs[0].metrics.all.class_iou[4], 100.0, 1e-12);
  EXPECT_EQ(hs[1].metrics.frames, 0);  // no scene has 7 frames: still a horizon, all skipped
  EXPECT_EQ(hs[1].skipped_end, 7);
}

// visa eval's driver (trainer/eval_driver.h) on the same tables: the rollout's pairs matched
// with their samples and put in time order, and the files of another dataset refused.
TEST(EvalDriverSamplesTest, PairsAreMatchedWithTheirSamplesAndPutInTimeOrder) {
  TwoScenes w;
  const std::string unknown = "0123456789abcdef0123456789abcdef";
  EvalFrames f;
  // Listed out of time order, with one frame of a sample the tables do not have.
  for (fs::path rel :
       {w.Rel("scene-0002", w.b[1]), w.Rel("scene-0001", w.a[1]), w.Rel("scene-0001", unknown),
        w.Rel("scene-0002", w.b[0]), w.Rel("scene-0001", w.a[0])}) {
    f.gts.push_back(rel);
    f.pairs.push_back({rel, "pred" / rel});
  }
  std::map<fs::path, int> sample_of;
  const EvalDataset data{w.root.string(), "v1.0-mini"};
  StatusOr<std::string> warning = MatchSamples(*w.ds, data, Protocol::kOcc3d, &f, &sample_of);
  ASSERT_TRUE(warning.ok()) << warning.status().ToString();
  EXPECT_EQ(*warning, "1 of 5 frames name no sample of v1.0-mini; left out of the rollout");
  EXPECT_EQ(sample_of.size(), 4u);
  std::vector<fs::path> order;
  for (const FramePair& p : f.pairs) order.push_back(p.gt);
  EXPECT_EQ(order, (std::vector<fs::path>{w.Rel("scene-0001", unknown), w.Rel("scene-0001", w.a[0]),
                                          w.Rel("scene-0001", w.a[1]), w.Rel("scene-0002", w.b[0]),
                                          w.Rel("scene-0002", w.b[1])}));
  EXPECT_EQ(f.pairs[0].sample, -1);
  for (size_t i = 1; i < f.pairs.size(); ++i) {
    EXPECT_EQ(f.pairs[i].sample, sample_of.at(f.pairs[i].gt));
    EXPECT_EQ(w.ds->sample(f.pairs[i].sample).token.Hex(), f.pairs[i].gt.parent_path().filename());
  }
}

TEST(EvalDriverSamplesTest, LabelsOfAnotherDatasetAndWindowsPastTheScenesAreRefused) {
  TwoScenes w;
  const EvalDataset data{w.root.string(), "v1.0-mini"};
  const fs::path rel = w.Rel("scene-0001", "0123456789abcdef0123456789abcdef");
  EvalFrames f;
  f.gts = {rel};
  f.pairs = {{rel, "pred" / rel}};
  std::map<fs::path, int> sample_of;
  StatusOr<std::string> r = MatchSamples(*w.ds, data, Protocol::kOcc3d, &f, &sample_of);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().message(), "--rollout: no ground-truth frame under --gt names a sample of " +
                                      w.root.string() + " v1.0-mini (first: " + rel.string() +
                                      "); is it the dataroot and version the labels were made "
                                      "from?");
  StatusOr<ForecastPlan> none =
      PlanForecastEval(*w.ds, data, f.gts, Protocol::kOcc3d, {1}, w.root / "pred", false);
  ASSERT_FALSE(none.ok());
  EXPECT_EQ(none.status().message().rfind("--forecast: no ground-truth frame under --gt names a "
                                          "sample of ",
                                          0),
            0u);
  // Scenes of five and two key frames: no start frame has a frame 5 key frames later.
  std::vector<fs::path> gts;
  for (const auto& [rel_of_sample, s] : w.sample_of) gts.push_back(rel_of_sample);
  StatusOr<ForecastPlan> plan =
      PlanForecastEval(*w.ds, data, gts, Protocol::kOcc3d, {5}, w.root / "pred", false);
  ASSERT_TRUE(plan.ok()) << plan.status().ToString();
  EXPECT_TRUE(plan->windows.empty());
  EXPECT_EQ(CheckForecastWindows(*plan).message(),
            "--forecast: evaluated 0 start frames: no frame under --gt has labelled frames (and "
            "forecasts) at every horizon up to +5 within its scene; nothing was evaluated");
  StatusOr<std::unique_ptr<nuscenes::Dataset>> nowhere =
      LoadEvalDataset({(w.root / "nowhere").string(), "v1.0-mini"});
  ASSERT_FALSE(nowhere.ok());
  EXPECT_EQ(
      nowhere.status().message().rfind("--dataroot " + (w.root / "nowhere").string() + ": ", 0),
      0u);
}

}  // namespace
}  // namespace visa::trainer

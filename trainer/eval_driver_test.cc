#include "trainer/eval_driver.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>

#include "tests/tooling/counting_job.h"
#include "tests/tooling/test_data.h"
#include "trainer/eval_inputs.h"

namespace visa::trainer {
namespace {

namespace fs = std::filesystem;

// A ground-truth tree in Occ3D's layout holding the real label of tests/data twice (two sample
// tokens of one scene), and an empty predictions root; removed with the object.
struct EvalTree {
  explicit EvalTree(const std::string& name) {
    root =
        fs::temp_directory_path() / ("visa_eval_driver_" + name + "_" + std::to_string(getpid()));
    fs::remove_all(root);
    gt = root / "gts";
    pred = root / "pred";
    for (const char* token : {"tok_a", "tok_b"}) {
      fs::create_directories(gt / "scene-0001" / token);
      fs::copy_file(visa::testing::TestDataPath("occ3d_sample/labels.npz"),
                    gt / "scene-0001" / token / "labels.npz");
    }
    fs::create_directories(pred);
  }
  ~EvalTree() { fs::remove_all(root); }
  EvalTree(const EvalTree&) = delete;
  EvalTree& operator=(const EvalTree&) = delete;

  fs::path root, gt, pred;
};

// The ground truth copied as the prediction of `token`: a perfect prediction.
void PredictPerfectly(const EvalTree& t, const std::string& token) {
  fs::create_directories(t.pred / "scene-0001" / token);
  fs::copy_file(t.gt / "scene-0001" / token / "labels.npz",
                t.pred / "scene-0001" / token / "labels.npz");
}

TEST(EvalDriverTest, GroundTruthIsFoundInTheProtocolsLayoutAndBadRootsAreNamed) {
  const EvalTree t("find");
  StatusOr<std::vector<fs::path>> gts = FindGroundTruth(t.pred, t.gt, Protocol::kOcc3d);
  ASSERT_TRUE(gts.ok()) << gts.status().ToString();
  EXPECT_EQ(*gts,
            (std::vector<fs::path>{"scene-0001/tok_a/labels.npz", "scene-0001/tok_b/labels.npz"}));
  // SurroundOcc's layout (.npy files) finds nothing here, and says what it reads.
  StatusOr<std::vector<fs::path>> none = FindGroundTruth(t.pred, t.gt, Protocol::kSurroundOcc);
  ASSERT_FALSE(none.ok());
  EXPECT_EQ(none.status().message().rfind("--gt " + t.gt.string() +
                                              ": no .npy files found "
                                              "(protocol surroundocc reads ",
                                          0),
            0u)
      << none.status().message();
  StatusOr<std::vector<fs::path>> no_pred =
      FindGroundTruth(t.root / "nowhere", t.gt, Protocol::kOcc3d);
  EXPECT_EQ(no_pred.status().message(),
            "--pred " + (t.root / "nowhere").string() + ": not a directory");
  StatusOr<std::vector<fs::path>> no_gt =
      FindGroundTruth(t.pred, t.gt / "scene-0001" / "tok_a" / "labels.npz", Protocol::kOcc3d);
  EXPECT_NE(no_gt.status().message().find(": not a directory"), std::string::npos);
  EXPECT_EQ(no_gt.status().message().rfind("--gt ", 0), 0u);
}

TEST(EvalDriverTest, FramesArePairedByRelativePathAndAMissingOneIsAnErrorUnlessAllowed) {
  const EvalTree t("pair");
  StatusOr<std::vector<fs::path>> gts = FindGroundTruth(t.pred, t.gt, Protocol::kOcc3d);
  ASSERT_TRUE(gts.ok());
  // No prediction at all: nothing would be evaluated, even with --allow-missing.
  StatusOr<EvalFrames> empty = PairWithPredictions(*gts, t.gt, t.pred, /*allow_missing=*/true);
  ASSERT_FALSE(empty.ok());
  EXPECT_EQ(empty.status().message().rfind("evaluated 0 frames: none of the 2 ground-truth "
                                           "frames under --gt ",
                                           0),
            0u)
      << empty.status().message();

  PredictPerfectly(t, "tok_a");
  StatusOr<EvalFrames> strict = PairWithPredictions(*gts, t.gt, t.pred, false);
  ASSERT_FALSE(strict.ok());
  EXPECT_EQ(strict.status().message(),
            "1 of 2 ground-truth frames have no prediction under --pred, first: "
            "scene-0001/tok_b/labels.npz (use --allow-missing to skip them)");
  StatusOr<EvalFrames> lenient = PairWithPredictions(*gts, t.gt, t.pred, true);
  ASSERT_TRUE(lenient.ok()) << lenient.status().ToString();
  ASSERT_EQ(lenient->pairs.size(), 1u);
  EXPECT_EQ(lenient->pairs[0].gt, fs::path("scene-0001/tok_a/labels.npz"));
  EXPECT_EQ(lenient->pairs[0].pred, t.pred / "scene-0001/tok_a/labels.npz");
  EXPECT_EQ(lenient->pairs[0].sample, -1);
  EXPECT_EQ(lenient->missing, (std::vector<fs::path>{"scene-0001/tok_b/labels.npz"}));
  EXPECT_EQ(lenient->gts.size(), 2u);
}

TEST(EvalDriverTest, PairedFramesAreScoredAndAStopBeforeTheFirstScoresNone) {
  const EvalTree t("score");
  PredictPerfectly(t, "tok_a");
  PredictPerfectly(t, "tok_b");
  StatusOr<std::vector<fs::path>> gts = FindGroundTruth(t.pred, t.gt, Protocol::kOcc3d);
  ASSERT_TRUE(gts.ok());
  StatusOr<EvalFrames> frames = PairWithPredictions(*gts, t.gt, t.pred, false);
  ASSERT_TRUE(frames.ok());
  const EvalRoots roots{t.gt, SpecFor(Protocol::kOcc3d)};
  StatusOr<FrameEvalResult> r = EvaluateFrames(*frames, roots, {}, nullptr);
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  EXPECT_FALSE(r->interrupted);
  EXPECT_EQ(r->metrics.frames, 2);
  EXPECT_DOUBLE_EQ(r->metrics.all.iou, 100.0);  // the prediction is the ground truth
  EXPECT_DOUBLE_EQ(r->metrics.all.miou, 100.0);
  EXPECT_TRUE(r->rollout.empty());

  visa::testing::CountingJob stop_at_once(/*stop_at_poll=*/1);
  StatusOr<FrameEvalResult> stopped = EvaluateFrames(*frames, roots, {}, &stop_at_once);
  ASSERT_TRUE(stopped.ok());
  EXPECT_TRUE(stopped->interrupted);
  EXPECT_EQ(stopped->metrics.frames, 0);

  // A prediction that cannot be read fails the run, naming the file.
  fs::resize_file(t.pred / "scene-0001/tok_b/labels.npz", 10);
  StatusOr<FrameEvalResult> broken = EvaluateFrames(*frames, roots, {}, nullptr);
  ASSERT_FALSE(broken.ok());
  EXPECT_NE(broken.status().message().find("tok_b/labels.npz"), std::string::npos)
      << broken.status().message();
}

}  // namespace
}  // namespace visa::trainer

// One hand-made frame scored under every protocol, each expectation worked out by hand from the
// upstream code it follows (file and line named beside it). The frame has what tells the
// protocols apart: ground-truth noise (0), a predicted 0, a class predicted but absent from the
// ground truth (bus) and thirteen classes absent from both.
//   a  noise -> 0      x2        e  car -> 0      x1   (a predicted 0)
//   b  noise -> car    x1        f  free -> car   x1
//   c  car -> car      x4        g  barrier -> barrier x3
//   d  car -> free     x2        h  free -> bus   x2
// Every other voxel is free -> free. The listed voxels are in the mask, the rest outside.
#include <gtest/gtest.h>

#include <cmath>

#include "trainer/occupancy_metrics.h"

namespace visa::trainer {
namespace {

struct ProtocolFrame {
  std::vector<uint8_t> gt = std::vector<uint8_t>(640000, kOccupancyFree);
  std::vector<uint8_t> pred = std::vector<uint8_t>(640000, kOccupancyFree);
  std::vector<uint8_t> mask = std::vector<uint8_t>(640000, 0);
  explicit ProtocolFrame(const GridSpec& g) {
    int next = 0;
    auto put = [&](int gt_label, int pred_label, int n) {
      for (int k = 0; k < n; ++k, ++next) {
        const int64_t v = g.Flat(100, 100 + next / 16, next % 16);
        gt[v] = gt_label, pred[v] = pred_label, mask[v] = 1;
      }
    };
    put(0, 0, 2);   // a
    put(0, 4, 1);   // b
    put(4, 4, 4);   // c
    put(4, 17, 2);  // d
    put(4, 0, 1);   // e
    put(17, 4, 1);  // f
    put(1, 1, 3);   // g
    put(17, 3, 2);  // h
  }
};

OccupancyMetrics Score(Protocol p, const GridSpec& g, bool with_mask = false) {
  ProtocolFrame f(g);
  OccupancyEvaluator e(p, g);
  EXPECT_TRUE(
      e.Add(f.gt, f.pred, with_mask ? std::span<const uint8_t>(f.mask) : std::span<const uint8_t>())
          .ok());
  return e.Result();
}

constexpr int kAbsentFromBoth = 13;  // of 1..16: all but barrier, bus and car

TEST(OccupancyProtocolsTest, GaussianWorldZeroesLabelZeroAndScoresAbsentClassesZero) {
  OccupancyMetrics m = Score(Protocol::kGaussianWorld, SurroundOccGrid());
  // GaussianWorld eval.py:115 IOUEvalBatch(n_classes=18, ignore=[0]); utils/iou_eval.py:172-173
  // zero conf[:, 0] (the predicted 0 row) and conf[:, :, 0] (the ground-truth 0 column): a, b
  // and e leave every class IoU. car: TP c4, FP f1, FN d2 -> 4/7.
  EXPECT_NEAR(m.all.class_iou[4], 100.0 * 4 / 7, 1e-9);
  EXPECT_NEAR(m.all.class_iou[1], 100.0, 1e-9);
  // iou_eval.py:187-189: union + 1e-15, so bus (FP 2) and the absent classes score 0.
  EXPECT_EQ(m.all.class_iou[3], 0.0);
  EXPECT_EQ(m.all.class_iou[2], 0.0);
  EXPECT_EQ(m.all.class_iou[0], 0.0);
  // eval.py:176: the mean of val_iou_sem[:, 1:17], classes 1..16.
  EXPECT_NEAR(m.all.miou, (100.0 * 4 / 7 + 100 + 0 + kAbsentFromBoth * 0) / 16, 1e-9);
  // eval.py:163-166, 177: occupied = (x > 0) & (x < 17) on both sides, every voxel, nothing
  // ignored. gt occupied c, d, e, g = 10; predicted b, c, f, g, h = 11; TP c + g = 7.
  EXPECT_NEAR(m.all.iou, 100.0 * 7 / (7 + 4 + 3), 1e-9);
  EXPECT_EQ(m.all.voxels, 640000);
  EXPECT_EQ(m.spec.miou_classes.size(), 16u);
}

TEST(OccupancyProtocolsTest, SurroundOccReadsZeroAsEmptyAndItsMeanOverAnAbsentClassIsNan) {
  ProtocolFrame f(SurroundOccGrid());
  // SurroundOcc's predictions use 0 for empty: the frame's free predictions become 0.
  for (uint8_t& p : f.pred) p = p == kOccupancyFree ? 0 : p;
  OccupancyEvaluator e(Protocol::kSurroundOcc, SurroundOccGrid());
  ASSERT_TRUE(e.Add(f.gt, f.pred).ok());
  OccupancyMetrics m = e.Result();
  // SurroundOcc datasets/evaluation_metrics.py:25-29 gt_to_voxel fills np.zeros: noise (a, b)
  // and absent voxels are both 0 = empty; the argmax over 17 channels predicts 0 for empty, so
  // e is empty too. car (lines 67-69): TP c4, predicted b1 + c4 + f1 = 6, gt c4 + d2 + e1 = 7
  // -> 4 / (6 + 7 - 4) (nuscenes_occupancy_dataset.py:207-211).
  EXPECT_NEAR(m.all.class_iou[4], 100.0 * 4 / 9, 1e-9);
  EXPECT_NEAR(m.all.class_iou[1], 100.0, 1e-9);
  EXPECT_EQ(m.all.class_iou[3], 0.0);           // bus: 0 / (2 + 0 - 0)
  EXPECT_TRUE(std::isnan(m.all.class_iou[2]));  // bicycle: 0 / 0
  // nuscenes_occupancy_dataset.py:215 np.mean(mean_ious[1:]): a NaN makes the mean NaN.
  EXPECT_TRUE(std::isnan(m.all.miou));
  EXPECT_TRUE(std::isnan(m.all.object_miou));
  const std::string table = FormatMetricsTable(m, "surroundocc");
  EXPECT_NE(table.find("mIoU undefined: absent from ground truth and prediction"),
            std::string::npos)
      << table;
  // evaluation_metrics.py:62-65: class 0 is the geometry, gt != 0 vs pred != 0. gt occupied c,
  // d, e, g = 10; predicted b, c, f, g, h = 11; TP 7.
  EXPECT_NEAR(m.all.iou, 100.0 * 7 / (7 + 4 + 3), 1e-9);
  EXPECT_EQ(m.all.voxels, 640000);  // mask = gt != 255: every voxel
  // Over classes that occur, the mean is defined: barrier 100, bus 0, car 4/9.
  EvalSpec s = SpecFor(Protocol::kSurroundOcc);
  s.miou_classes = {1, 3, 4};
  EXPECT_NEAR(MetricsFromConfusion(e.confusion(), s).miou, (100.0 + 0 + 100.0 * 4 / 9) / 3, 1e-9);
}

TEST(OccupancyProtocolsTest, GaussianFormerLeavesOutGroundTruthNoiseAndCountsAPredictedZero) {
  OccupancyMetrics m = Score(Protocol::kGaussianFormer, SurroundOccGrid());
  // GaussianFormer dataset/transform_3d.py:507-512 occ_cam_mask = label != 0, applied in
  // misc/metric_util.py:53-55: a and b are not scored. car (lines 57-61): TP c4, predicted
  // c4 + f1 = 5, seen c4 + d2 + e1 = 7 -> 4 / (7 + 5 - 4).
  EXPECT_NEAR(m.all.class_iou[4], 50.0, 1e-9);
  // metric_util.py:85-86: total_seen == 0 -> IoU 1, bus (predicted, never seen) included.
  EXPECT_EQ(m.all.class_iou[3], 100.0);
  EXPECT_NEAR(m.all.miou, (50.0 + 100 + 100 + kAbsentFromBoth * 100) / 16, 1e-9);
  // metric_util.py:63-66, 106-108: occupied = != 17, so the predicted 0 (e) is occupied.
  // gt occupied c, d, e, g = 10; predicted occupied among the scored c, e, f, g, h = 11; TP 8.
  EXPECT_NEAR(m.all.iou, 100.0 * 8 / (8 + 3 + 2), 1e-9);
  EXPECT_EQ(m.all.voxels, 640000 - 3);
}

TEST(OccupancyProtocolsTest, OccWorldScoresNoiseAsAClassAndEveryVoxel) {
  OccupancyMetrics m = Score(Protocol::kOccWorld, Occ3dGrid());
  // OccWorld utils/metric_util.py:28-36 with ignore_label -100 (eval_metric_stp3.py:185) and
  // unique_label 0..16 (config/occworld.py:204): others is a class. TP a2, seen a + b = 3,
  // predicted a + e = 3 -> 2/4.
  EXPECT_NEAR(m.all.class_iou[0], 50.0, 1e-9);
  EXPECT_NEAR(m.all.class_iou[4], 100.0 * 4 / 9, 1e-9);  // predicted b, c, f; seen c, d, e
  EXPECT_EQ(m.all.class_iou[3], 100.0);                  // lines 45-47: total_seen == 0 -> 1
  EXPECT_NEAR(m.all.miou, (50.0 + 100.0 * 4 / 9 + 100 + 100 + kAbsentFromBoth * 100) / 17, 1e-9);
  // eval_metric_stp3.py:260-262 and model/TransVQVAE.py:299-303: occupied = != 17. gt
  // occupied a, b, c, d, e, g = 13; predicted a, b, c, e, f, g, h = 14; TP 11.
  EXPECT_NEAR(m.all.iou, 100.0 * 11 / (11 + 3 + 2), 1e-9);
  EXPECT_EQ(m.all.voxels, 640000);
}

TEST(OccupancyProtocolsTest, Occ3dScoresTheCameraMaskAndLeavesOutClassesAbsentFromBoth) {
  OccupancyMetrics m = Score(Protocol::kOcc3d, Occ3dGrid(), /*with_mask=*/true);
  // CVPR2023-3D-Occupancy-Prediction projects/mmdet3d_plugin/datasets/occ_metrics.py:123-125
  // (mask_camera), 106-108 (per_class_iu: diag / (rows + cols - diag)), 137-144 (nanmean over
  // 0..16). Only the 16 listed voxels are in the mask.
  EXPECT_EQ(m.all.voxels, 16);
  EXPECT_NEAR(m.all.class_iou[0], 50.0, 1e-9);
  EXPECT_NEAR(m.all.class_iou[4], 100.0 * 4 / 9, 1e-9);
  EXPECT_EQ(m.all.class_iou[3], 0.0);           // predicted, never in the gt: 0 / 2
  EXPECT_TRUE(std::isnan(m.all.class_iou[2]));  // 0 / 0: left out
  EXPECT_NEAR(m.all.miou, (50.0 + 100.0 * 4 / 9 + 100 + 0) / 4, 1e-9);
  // The challenge has no geometry IoU; this project's is != 17 over the mask.
  EXPECT_NEAR(m.all.iou, 100.0 * 11 / (11 + 3 + 2), 1e-9);
}

TEST(OccupancyProtocolsTest, RefusesAPredictionInTheOtherEmptyConvention) {
  ProtocolFrame f(SurroundOccGrid());
  EvalSpec so = SpecFor(Protocol::kSurroundOcc), gf = SpecFor(Protocol::kGaussianFormer);
  // A 17-empty file under surroundocc: the message names the protocols to use and why.
  Status s = CheckEmptyLabelConvention(f.pred, so, "pred/a.npy");
  ASSERT_EQ(s.code(), StatusCode::kInvalidArgument);
  EXPECT_NE(s.message().find("pred/a.npy"), std::string::npos);
  EXPECT_NE(s.message().find("--protocol gaussianformer"), std::string::npos) << s.message();
  EXPECT_NE(s.message().find("used to mean"), std::string::npos) << s.message();
  EXPECT_TRUE(CheckEmptyLabelConvention(f.pred, gf, "x").ok());
  // A SurroundOcc file (0 = empty, no 17) under a 17-empty protocol.
  for (uint8_t& p : f.pred) p = p == kOccupancyFree ? 0 : p;
  s = CheckEmptyLabelConvention(f.pred, gf, "pred/b.npy");
  ASSERT_EQ(s.code(), StatusCode::kInvalidArgument);
  EXPECT_NE(s.message().find("--protocol surroundocc"), std::string::npos) << s.message();
  EXPECT_TRUE(CheckEmptyLabelConvention(f.pred, so, "x").ok());
  // Occupied everywhere but mostly not 0 is a prediction, not a convention mistake.
  std::vector<uint8_t> dense(640000, 11);
  EXPECT_TRUE(CheckEmptyLabelConvention(dense, gf, "x").ok());
}

TEST(OccupancyProtocolsTest, NamesAndDescriptions) {
  EXPECT_EQ(ProtocolNames(), "occworld, occ3d, gaussianformer, gaussianworld or surroundocc");
  for (Protocol p : {Protocol::kOccWorld, Protocol::kOcc3d, Protocol::kGaussianFormer,
                     Protocol::kGaussianWorld, Protocol::kSurroundOcc}) {
    EXPECT_EQ(ProtocolFromName(ProtocolName(p)), p);
  }
  EXPECT_FALSE(ProtocolFromName("surround").has_value());
  EXPECT_TRUE(ReadsOcc3dLabels(Protocol::kOcc3d));
  EXPECT_FALSE(ReadsOcc3dLabels(Protocol::kGaussianWorld));
  EXPECT_EQ(AbsentClassFromName("zero"), AbsentClass::kZero);
  EXPECT_EQ(AbsentClassFromName("nan"), AbsentClass::kNan);
  EXPECT_NE(SpecFor(Protocol::kGaussianWorld).Describe().find("classes 1-16 (0 and 17 empty)"),
            std::string::npos);
  EXPECT_NE(SpecFor(Protocol::kSurroundOcc).Describe().find("0 is empty"), std::string::npos);
}

}  // namespace
}  // namespace visa::trainer

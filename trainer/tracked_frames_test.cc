// Grounding from tracks: frames built from a tracking file (tracks/tracked_dataset.h) carry the
// tracker's boxes, keyed as `visa extract --tracks` keys their crops, so the audits of tracked
// crops match them and the losses run on them unchanged.
#include <gtest/gtest.h>

#include "nuscenes/reader.h"
#include "sim/nuscenes_tables.h"
#include "tests/tooling/subprocess.h"
#include "tracks/tracked_dataset.h"
#include "trainer/audit_match.h"
#include "trainer/nuscenes_frames.h"

namespace visa::trainer {
namespace {

TEST(TrackedFramesTest, FramesFromATrackingFileMatchTheAuditsOfTrackedCrops) {
  const std::string root = visa::testing::MakeTempDir("tracked-frames");
  sim::TablesBuilder b(4);
  b.SetRig(sim::RealCameraRig(), sim::RealLidarPose());
  const std::string scene = b.AddScene("scene-0001");
  const std::string car = b.AddInstance("vehicle.car");
  nuscenes::Box3D box;
  box.center = {10, 2, 0.8};
  box.size = {1.9, 4.5, 1.6};
  for (int i = 0; i < 2; ++i) {
    const std::string s = b.AddSample(scene, 1000000 + 500000 * i, nuscenes::Pose());
    b.AddAnnotation(s, car, box, 30, "4");
  }
  ASSERT_TRUE(b.Write(root, "v1.0-test").ok());
  auto ds = nuscenes::LoadDataset({root, "v1.0-test"});
  ASSERT_TRUE(ds.ok()) << ds.status().ToString();

  // The tracker saw the car as a truck, 0.3 m off, under id "5".
  tracks::Submission t;
  t.kind = tracks::SubmissionKind::kTracking;
  t.track_ids = {"5"};
  for (int s : (*ds)->scene(0).samples) {
    tracks::SubmissionBox tb;
    tb.translation = {10.3, 2, 0.8};
    tb.size = {1.9, 4.5, 1.6};
    tb.rotation = {1, 0, 0, 0};
    tb.object_class = ObjectClass::kTruck;
    tb.track = 0;
    tb.score = 0.7;
    t.samples.push_back({s, {tb}});
  }
  auto tracked = tracks::TrackedDataset(**ds, t);
  ASSERT_TRUE(tracked.ok()) << tracked.status().ToString();
  const std::string key = tracks::TrackKey((*ds)->scene(0).token.Hex(), "5");

  StatusOr<Frame> gt = FrameFromSample(**ds, 1, OccupancyFrame::kEgo);
  StatusOr<Frame> f = FrameFromSample(**tracked, 1, OccupancyFrame::kEgo);
  ASSERT_TRUE(gt.ok() && f.ok());
  ASSERT_EQ(f->boxes.size(), 1u);
  const FrameBox& fb = f->boxes[0];
  EXPECT_EQ(fb.instance_token, key);
  EXPECT_EQ(fb.cls, ObjectClass::kTruck);  // the tracker's class is y_obj
  EXPECT_EQ(f->sample_token, gt->sample_token);
  EXPECT_NEAR(fb.box.center.x() - gt->boxes[0].box.center.x(), 0.3, 1e-9);
  EXPECT_EQ(AuditKeyOf(*f, fb), key);

  // The audit of the track's crop (taken in frame 0) matches the box in frame 1 (broadcast).
  AuditRecord audit;
  audit.crop.audit_key = key;
  audit.crop.instance_token = key;
  audit.crop.sample_token = (*ds)->sample((*ds)->scene(0).samples[0]).token.Hex();
  audit.crop.frame_index = 0;
  audit.status = AuditStatus::kValid;
  const AuditLookup lookup = [&](const std::string& k) { return k == key ? &audit : nullptr; };
  EXPECT_EQ(MatchAudit(*f, fb, lookup, VisaOptions()), &audit);
  EXPECT_EQ(MatchAudit(*gt, gt->boxes[0], lookup, VisaOptions()),
            nullptr);  // never an annotation's
}

}  // namespace
}  // namespace visa::trainer

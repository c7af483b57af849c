#include "tracks/tracked_dataset.h"

#include <gtest/gtest.h>

#include "core/record_limits.h"
#include "nuscenes/reader.h"
#include "nuscenes/selection.h"
#include "nuscenes/test_scenes.h"
#include "sim/nuscenes_tables.h"
#include "tests/tooling/subprocess.h"

namespace visa::tracks {
namespace {

// One scene of three samples with a car 12 m ahead and a barrier 9 m ahead, both annotated.
std::unique_ptr<nuscenes::Dataset> Scene() {
  const std::string root = visa::testing::MakeTempDir("tracked");
  sim::TablesBuilder b(21);
  b.SetRig(sim::RealCameraRig(), sim::RealLidarPose());
  const std::string scene = b.AddScene("scene-0001");
  const std::string car = b.AddInstance("vehicle.car"),
                    bar = b.AddInstance("movable_object.barrier");
  for (int i = 0; i < 3; ++i) {
    const std::string s = b.AddSample(scene, 1000000 + 500000 * i, nuscenes::Pose());
    b.AddAnnotation(s, car, nuscenes::Upright(12 + 0.5 * i, 1, 1.9, 4.5, 1.6, 0.2), 40, "4");
    b.AddAnnotation(s, bar, nuscenes::Upright(9, -3, 2.0, 0.5, 1.0), 10, "4");
  }
  EXPECT_TRUE(b.Write(root, "v1.0-test").ok());
  auto ds = nuscenes::LoadDataset({root, "v1.0-test"});
  EXPECT_TRUE(ds.ok()) << ds.status().ToString();
  return std::move(*ds);
}

// The annotations as a tracking submission: track "7" for the car, "a/b" for the barrier.
Submission AsTracks(const nuscenes::Dataset& ds) {
  Submission t;
  t.kind = SubmissionKind::kTracking;
  t.track_ids = {"7", "a/b"};
  for (int s : ds.scene(0).samples) {
    SampleBoxes sb{s, {}};
    for (int a : ds.sample(s).annotations) {
      const nuscenes::Annotation& ann = ds.annotation(a);
      SubmissionBox b;
      b.translation = {ann.translation.x(), ann.translation.y(), ann.translation.z()};
      b.size = {ann.size.x(), ann.size.y(), ann.size.z()};
      b.rotation = {ann.rotation.w(), ann.rotation.x(), ann.rotation.y(), ann.rotation.z()};
      b.object_class = *ds.CategoryOf(a).object_class;
      b.track = b.object_class == ObjectClass::kCar ? 0 : 1;
      b.score = 0.8;
      sb.boxes.push_back(b);
    }
    t.samples.push_back(sb);
  }
  return t;
}

TEST(TrackedDataset, TracksBecomeInstancesWithNamespacedKeys) {
  auto ds = Scene();
  auto tracked = TrackedDataset(*ds, AsTracks(*ds));
  ASSERT_TRUE(tracked.ok()) << tracked.status().ToString();
  const nuscenes::Dataset& t = **tracked;
  const std::string scene = ds->scene(0).token.Hex();
  ASSERT_EQ(t.instances().size(), 2u);
  EXPECT_EQ(t.InstanceKey(0), "track-" + scene + "-7");
  EXPECT_EQ(t.InstanceKey(1).rfind("track-" + scene + "-:", 0), 0u);  // "a/b" is hashed
  EXPECT_EQ(t.InstanceKey(1).size(), 6 + 32 + 2 + 16u);
  EXPECT_TRUE(IsTrackKey(t.InstanceKey(0)));
  for (int i : {0, 1}) EXPECT_TRUE(ValidateAuditKey(t.InstanceKey(i), "key").ok()) << i;
  EXPECT_FALSE(IsTrackKey(ds->InstanceKey(0)));
  ASSERT_EQ(t.annotations().size(), 6u);
  EXPECT_EQ(t.instance(0).annotations.size(), 3u);
  const nuscenes::Annotation& mid = t.annotation(t.instance(0).annotations[1]);
  EXPECT_EQ(mid.prev, t.instance(0).annotations[0]);
  EXPECT_EQ(mid.next, t.instance(0).annotations[2]);
  EXPECT_EQ(t.CategoryOf(t.instance(1).annotations[0]).name, "tracker.barrier");
  EXPECT_EQ(t.CategoryOf(t.instance(1).annotations[0]).object_class, ObjectClass::kBarrier);
  EXPECT_EQ(t.samples().size(), ds->samples().size());
  EXPECT_EQ(t.sample(0).annotations.size(), 2u);
}

TEST(TrackedDataset, CropsOfTracksFollowTheSameViewRuleAsAnnotations) {
  auto ds = Scene();
  auto tracked = TrackedDataset(*ds, AsTracks(*ds));
  ASSERT_TRUE(tracked.ok());
  nuscenes::SelectOptions o;
  o.views = 2;
  const std::vector<nuscenes::PlannedCrop> gt = nuscenes::PlanCrops(*ds, o);
  const std::vector<nuscenes::PlannedCrop> tr = nuscenes::PlanCrops(**tracked, o);
  ASSERT_FALSE(gt.empty());
  ASSERT_EQ(tr.size(), gt.size());
  // The same boxes give the same views (camera, sample, tight box); only the keys and the
  // class's source differ.
  auto by_class_and_rank = [](const std::vector<nuscenes::PlannedCrop>& plan, ObjectClass c,
                              int rank) -> const CropRecord* {
    for (const auto& p : plan) {
      if (p.record.annotation_class == c && p.record.view_rank == rank) return &p.record;
    }
    return nullptr;
  };
  for (ObjectClass c : {ObjectClass::kCar, ObjectClass::kBarrier}) {
    for (int rank : {0, 1}) {
      const CropRecord* g = by_class_and_rank(gt, c, rank);
      const CropRecord* r = by_class_and_rank(tr, c, rank);
      ASSERT_TRUE(g && r) << ObjectClassName(c) << " view " << rank;
      EXPECT_EQ(r->camera, g->camera);
      EXPECT_EQ(r->sample_token, g->sample_token);
      EXPECT_EQ(r->tight_box.x0, g->tight_box.x0);
      EXPECT_EQ(r->padded_box.x1, g->padded_box.x1);
      EXPECT_TRUE(IsTrackKey(r->audit_key)) << r->audit_key;
      EXPECT_TRUE(IsTrackKey(r->instance_token));
      EXPECT_EQ(r->category_name, "tracker." + std::string(ObjectClassName(c)));
      if (rank > 0) {
        EXPECT_EQ(r->instance_key, r->instance_token);
      }
    }
  }
}

TEST(TrackedDataset, TheMajorityClassNamesATrack) {
  auto ds = Scene();
  Submission t = AsTracks(*ds);
  // Track 7 is called a truck in one of its three frames: it stays a car.
  t.samples[1].boxes[0].object_class = ObjectClass::kTruck;
  auto tracked = TrackedDataset(*ds, t);
  ASSERT_TRUE(tracked.ok());
  EXPECT_EQ((*tracked)->categories()[(*tracked)->instance(0).category].object_class,
            ObjectClass::kCar);
  Submission none;
  none.kind = SubmissionKind::kTracking;
  EXPECT_FALSE(TrackedDataset(*ds, none).ok());
  none.kind = SubmissionKind::kDetection;
  EXPECT_NE(TrackedDataset(*ds, none).status().message().find("tracking submission"),
            std::string::npos);
}

}  // namespace
}  // namespace visa::tracks

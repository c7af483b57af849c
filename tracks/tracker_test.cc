#include "tracks/tracker.h"

#include <gtest/gtest.h>

#include <fstream>

#include "nuscenes/reader.h"
#include "sim/nuscenes_tables.h"
#include "tests/tooling/subprocess.h"

namespace visa::tracks {
namespace {

constexpr int kFrames = 6;

// Two scenes of kFrames samples, 0.5 s apart (nuScenes key frames).
std::unique_ptr<nuscenes::Dataset> TwoScenes() {
  const std::string root = visa::testing::MakeTempDir("tracker");
  sim::TablesBuilder b(9);
  b.SetRig(sim::RealCameraRig(), sim::RealLidarPose());
  for (const char* name : {"scene-0001", "scene-0002"}) {
    const std::string scene = b.AddScene(name);
    for (int i = 0; i < kFrames; ++i) b.AddSample(scene, 1000000 + 500000 * i, nuscenes::Pose());
  }
  EXPECT_TRUE(b.Write(root, "v1.0-test").ok());
  auto ds = nuscenes::LoadDataset({root, "v1.0-test"});
  EXPECT_TRUE(ds.ok()) << ds.status().ToString();
  return std::move(*ds);
}

SubmissionBox Det(double x, double y, double vx, ObjectClass c = ObjectClass::kCar,
                  double score = 0.9) {
  SubmissionBox b;
  b.translation = {x, y, 1};
  b.size = {1.9, 4.5, 1.6};
  b.rotation = {1, 0, 0, 0};
  b.velocity = {vx, 0};
  b.object_class = c;
  b.score = score;
  return b;
}

// Detections of scene 0: frame -> boxes.
Submission Detections(const nuscenes::Dataset& ds,
                      const std::vector<std::vector<SubmissionBox>>& frames) {
  Submission s;
  s.kind = SubmissionKind::kDetection;
  s.meta = {{"use_camera", "true"}};
  for (size_t f = 0; f < frames.size(); ++f)
    s.samples.push_back({ds.scene(0).samples[f], frames[f]});
  return s;
}

// The track id of each written box, frame by frame.
std::vector<std::vector<std::string>> Ids(const Submission& t) {
  std::vector<std::vector<std::string>> ids;
  for (const SampleBoxes& s : t.samples) {
    ids.emplace_back();
    for (const SubmissionBox& b : s.boxes) ids.back().push_back(t.track_ids[b.track]);
  }
  return ids;
}

using Frames = std::vector<std::vector<std::string>>;

TEST(Tracker, VelocityStepKeepsAFastCarOneTrack) {
  auto ds = TwoScenes();
  // 10 m/s: 5 m between frames, beyond the car's 4 m gate unless the velocity is used.
  std::vector<std::vector<SubmissionBox>> moving, unknown_velocity;
  for (int f = 0; f < 3; ++f) {
    moving.push_back({Det(5.0 * f, 0, 10)});
    unknown_velocity.push_back({Det(5.0 * f, 0, 0)});
  }
  TrackStats st;
  auto t = TrackDetections(Detections(*ds, moving), *ds, TrackerOptions(), nullptr, &st);
  ASSERT_TRUE(t.ok()) << t.status().ToString();
  EXPECT_EQ(Ids(*t), (Frames{{"1"}, {"1"}, {"1"}, {}, {}, {}}));
  EXPECT_EQ(st.tracks, 1);
  EXPECT_EQ(st.samples, kFrames);  // every sample of the scene is written
  EXPECT_EQ(st.missing_samples, kFrames - 3);
  EXPECT_EQ(st.scenes, 1);  // the scene without detections is not
  t = TrackDetections(Detections(*ds, unknown_velocity), *ds, TrackerOptions(), nullptr, &st);
  ASSERT_TRUE(t.ok());
  EXPECT_EQ(Ids(*t), (Frames{{"1"}, {"2"}, {"3"}, {}, {}, {}}));
}

TEST(Tracker, GatesAreByClassAndClassesNeverMix) {
  auto ds = TwoScenes();
  // A pedestrian 1.5 m on: beyond its 1 m gate; a car 1.5 m on: within 4 m.
  std::vector<std::vector<SubmissionBox>> frames = {
      {Det(0, 0, 0, ObjectClass::kPedestrian), Det(20, 0, 0)},
      {Det(1.5, 0, 0, ObjectClass::kPedestrian), Det(21.5, 0, 0)},
      {Det(21.5, 0, 0, ObjectClass::kTruck)}};
  auto t = TrackDetections(Detections(*ds, frames), *ds, TrackerOptions(), nullptr, nullptr);
  ASSERT_TRUE(t.ok());
  EXPECT_EQ(Ids(*t)[0], (std::vector<std::string>{"1", "2"}));
  EXPECT_EQ(Ids(*t)[1], (std::vector<std::string>{"3", "2"}));  // pedestrian new; car kept
  EXPECT_EQ(Ids(*t)[2], (std::vector<std::string>{"4"}));       // a truck never takes a car
  TrackerOptions wide;
  wide.gate_m[Index(ObjectClass::kPedestrian)] = 2;
  t = TrackDetections(Detections(*ds, frames), *ds, wide, nullptr, nullptr);
  EXPECT_EQ(Ids(*t)[1], (std::vector<std::string>{"1", "2"}));
}

TEST(Tracker, HigherScoreTakesTheTrackFirst) {
  auto ds = TwoScenes();
  // Two detections near one track: the nearer one has the lower score and loses it.
  std::vector<std::vector<SubmissionBox>> frames = {
      {Det(0, 0, 0)},
      {Det(0.5, 0, 0, ObjectClass::kCar, 0.3), Det(2, 0, 0, ObjectClass::kCar, 0.8)}};
  auto t = TrackDetections(Detections(*ds, frames), *ds, TrackerOptions(), nullptr, nullptr);
  ASSERT_TRUE(t.ok());
  EXPECT_EQ(Ids(*t)[1], (std::vector<std::string>{"1", "2"}));  // by score: 0.8 first
  EXPECT_EQ(t->samples[1].boxes[0].score, 0.8);
}

TEST(Tracker, MaxAgeBridgesShortGapsOnly) {
  auto ds = TwoScenes();
  // Seen in frames 0 and 3, moving at 2 m/s: two frames missed, bridged with max_age 3.
  std::vector<std::vector<SubmissionBox>> frames(kFrames);
  frames[0] = {Det(0, 0, 2)};
  frames[3] = {Det(3, 0, 2)};
  auto t = TrackDetections(Detections(*ds, frames), *ds, TrackerOptions(), nullptr, nullptr);
  ASSERT_TRUE(t.ok());
  EXPECT_EQ(Ids(*t), (Frames{{"1"}, {}, {}, {"1"}, {}, {}}));
  TrackerOptions short_memory;
  short_memory.max_age = 2;
  t = TrackDetections(Detections(*ds, frames), *ds, short_memory, nullptr, nullptr);
  EXPECT_EQ(Ids(*t), (Frames{{"1"}, {}, {}, {"2"}, {}, {}}));
}

TEST(Tracker, LowScoresContinueTracksButStartNone) {
  auto ds = TwoScenes();
  std::vector<std::vector<SubmissionBox>> frames = {
      {Det(0, 0, 0), Det(50, 0, 0, ObjectClass::kCar, 0.05)},
      {Det(0, 0, 0, ObjectClass::kCar, 0.05), Det(50, 0, 0, ObjectClass::kCar, 0.05)}};
  TrackStats st;
  auto t = TrackDetections(Detections(*ds, frames), *ds, TrackerOptions(), nullptr, &st);
  ASSERT_TRUE(t.ok());
  EXPECT_EQ(Ids(*t)[0], (std::vector<std::string>{"1"}));
  EXPECT_EQ(Ids(*t)[1], (std::vector<std::string>{"1"}));
  EXPECT_EQ(st.unborn, 2);
  TrackerOptions all;
  all.min_score = 0;  // CenterPoint's nuScenes tracker: every detection may start a track
  t = TrackDetections(Detections(*ds, frames), *ds, all, nullptr, nullptr);
  EXPECT_EQ(Ids(*t)[0], (std::vector<std::string>{"1", "2"}));
  EXPECT_EQ(Ids(*t)[1], (std::vector<std::string>{"1", "2"}));
}

TEST(Tracker, TracksAllTenClassesAndWritesAFileTheReaderTakes) {
  auto ds = TwoScenes();
  std::vector<SubmissionBox> frame;
  for (int c = 0; c < kNumObjectClasses; ++c)
    frame.push_back(Det(30.0 * c, 0, 0, ObjectClassAt(c)));
  auto t =
      TrackDetections(Detections(*ds, {frame, frame}), *ds, TrackerOptions(), nullptr, nullptr);
  ASSERT_TRUE(t.ok());
  EXPECT_EQ(t->track_ids.size(), 10u);
  EXPECT_EQ(t->samples[1].boxes.size(), 10u);
  const std::string path = visa::testing::MakeTempDir("tracker-out") + "/tracks.json";
  ASSERT_TRUE(WriteSubmission(*t, *ds, path).ok());
  auto back = ReadSubmission(path, SubmissionKind::kTracking, *ds);
  ASSERT_TRUE(back.ok()) << back.status().ToString();
  EXPECT_EQ(SubmissionText(*back, *ds), SubmissionText(*t, *ds));
  // Deterministic.
  auto again =
      TrackDetections(Detections(*ds, {frame, frame}), *ds, TrackerOptions(), nullptr, nullptr);
  EXPECT_EQ(SubmissionText(*again, *ds), SubmissionText(*t, *ds));
}

TEST(Tracker, RefusesBadOptionsAndEmptyInput) {
  auto ds = TwoScenes();
  TrackerOptions o;
  o.max_age = 0;
  EXPECT_FALSE(TrackDetections(Detections(*ds, {{Det(0, 0, 0)}}), *ds, o, nullptr, nullptr).ok());
  o = TrackerOptions();
  o.gate_m[0] = -1;
  auto t = TrackDetections(Detections(*ds, {{Det(0, 0, 0)}}), *ds, o, nullptr, nullptr);
  EXPECT_NE(t.status().message().find("gate of barrier"), std::string::npos);
  Submission none;
  t = TrackDetections(none, *ds, TrackerOptions(), nullptr, nullptr);
  EXPECT_NE(t.status().message().find("nothing to track"), std::string::npos);
}

}  // namespace
}  // namespace visa::tracks

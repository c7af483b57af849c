#include "tracks/submission.h"

#include <gtest/gtest.h>
#include <sys/stat.h>

#include <fstream>

#include "nuscenes/reader.h"
#include "nuscenes/test_scenes.h"
#include "sim/nuscenes_tables.h"
#include "tests/tooling/counting_job.h"
#include "tests/tooling/subprocess.h"

namespace visa::tracks {
namespace {

struct World {
  std::string root;
  std::unique_ptr<nuscenes::Dataset> ds;
  std::vector<std::string> samples;  // tokens, in time order
};

World MakeWorld() {
  World w;
  w.root = visa::testing::MakeTempDir("submission");
  sim::TablesBuilder b(5);
  b.SetRig(sim::RealCameraRig(), sim::RealLidarPose());
  const std::string scene = b.AddScene("scene-0001");
  const std::string car = b.AddInstance("vehicle.car");
  for (int i = 0; i < 3; ++i) {
    nuscenes::Pose ego;
    ego.translation = {100.0 + 5 * i, 200, 0};
    const std::string s = b.AddSample(scene, 1000000 + 500000 * i, ego);
    w.samples.push_back(s);
    b.AddAnnotation(s, car, nuscenes::Upright(110.0 + 5 * i, 203, 1.9, 4.5, 1.6), 40, "4");
  }
  EXPECT_TRUE(b.Write(w.root, "v1.0-test").ok());
  auto ds = nuscenes::LoadDataset({w.root, "v1.0-test"});
  EXPECT_TRUE(ds.ok()) << ds.status().ToString();
  w.ds = std::move(*ds);
  return w;
}

std::string Write(const World& w, const std::string& name, const std::string& text) {
  const std::string path = w.root + "/" + name;
  std::ofstream(path, std::ios::binary) << text;
  return path;
}

std::string DetBox(const std::string& token, const std::string& extra = "",
                   const std::string& name = "car", const std::string& score = "0.8") {
  return "{\"sample_token\": \"" + token +
         "\", \"translation\": [110.5, 203.25, 0.8], \"size\": [1.9, 4.5, 1.6], "
         "\"rotation\": [1, 0, 0, 0], \"velocity\": [10, 0], \"detection_name\": \"" +
         name + "\", \"detection_score\": " + score + ", \"attribute_name\": \"\"" + extra + "}";
}

std::string TrackBox(const std::string& token, const std::string& id, const std::string& name) {
  return "{\"sample_token\": \"" + token +
         "\", \"translation\": [110.5, 203.25, 0.8], \"size\": [1.9, 4.5, 1.6], "
         "\"rotation\": [0.7071067811865476, 0, 0, 0.7071067811865475], \"velocity\": [0.1, "
         "-2e-05], "
         "\"tracking_id\": \"" +
         id + "\", \"tracking_name\": \"" + name + "\", \"tracking_score\": 0.5}";
}

const std::string kMeta =
    "\"meta\": {\"use_camera\": true, \"use_lidar\": false, \"use_radar\": false, "
    "\"use_map\": false, \"use_external\": false}";

TEST(Submission, ReadsADetectionFile) {
  World w = MakeWorld();
  const std::string text = "{" + kMeta + ",\n\"results\": {\n\"" + w.samples[1] + "\": [\n" +
                           DetBox(w.samples[1], ", \"num_pts\": 3, \"ego_translation\": [1,2,3]") +
                           ",\n" + DetBox(w.samples[1], "", "traffic_cone", "0.25") + "],\n\"" +
                           w.samples[0] + "\": []}}";
  StatusOr<Submission> s =
      ReadSubmission(Write(w, "det.json", text), SubmissionKind::kDetection, *w.ds);
  ASSERT_TRUE(s.ok()) << s.status().ToString();
  ASSERT_EQ(s->samples.size(), 2u);
  EXPECT_EQ(w.ds->sample(s->samples[0].sample).token.Hex(), w.samples[1]);  // file order
  ASSERT_EQ(s->samples[0].boxes.size(), 2u);
  const SubmissionBox& b = s->samples[0].boxes[0];
  EXPECT_EQ(b.translation[1], 203.25);
  EXPECT_EQ(b.velocity[0], 10);
  EXPECT_EQ(b.object_class, ObjectClass::kCar);
  EXPECT_EQ(s->samples[0].boxes[1].object_class, ObjectClass::kTrafficCone);
  EXPECT_EQ(s->samples[0].boxes[1].score, 0.25);
  EXPECT_EQ(b.attribute, -1);
  EXPECT_TRUE(s->samples[1].boxes.empty());
  ASSERT_EQ(s->meta.size(), 5u);
  EXPECT_EQ(s->meta[0].key, "use_camera");
  EXPECT_EQ(s->meta[0].json, "true");
  EXPECT_EQ(s->BoxCount(), 2);
}

TEST(Submission, TrackingFileKeepsTheExtraClassesOutOfResults) {
  World w = MakeWorld();
  const std::string text = "{" + kMeta + ", \"results\": {\"" + w.samples[0] + "\": [" +
                           TrackBox(w.samples[0], "a", "car") + "]}, \"visa_extra_results\": {\"" +
                           w.samples[0] + "\": [" + TrackBox(w.samples[0], "b", "barrier") + "]}}";
  StatusOr<Submission> s =
      ReadSubmission(Write(w, "trk.json", text), SubmissionKind::kTracking, *w.ds);
  ASSERT_TRUE(s.ok()) << s.status().ToString();
  ASSERT_EQ(s->samples.size(), 1u);
  ASSERT_EQ(s->samples[0].boxes.size(), 2u);
  EXPECT_EQ(s->samples[0].boxes[1].object_class, ObjectClass::kBarrier);
  EXPECT_EQ(s->track_ids, (std::vector<std::string>{"a", "b"}));
  // The written file puts the barrier back under visa_extra_results, never under results.
  const std::string out = SubmissionText(*s, *w.ds);
  const size_t extra = out.find("\"visa_extra_results\"");
  ASSERT_NE(extra, std::string::npos);
  EXPECT_GT(out.find("barrier"), extra);
  EXPECT_LT(out.find("\"car\""), extra);
}

TEST(Submission, RoundTripOfAWrittenFileIsIdentical) {
  World w = MakeWorld();
  // A devkit-style file: indented, other key order, fields the format does not use.
  const std::string text =
      "{\n  \"results\": {\n    \"" + w.samples[2] + "\": [\n      " +
      TrackBox(w.samples[2], "7", "pedestrian") + ",\n      " + TrackBox(w.samples[2], "8", "car") +
      "\n    ],\n    \"" + w.samples[0] + "\": [],\n    \"" + w.samples[1] + "\": [" +
      TrackBox(w.samples[1], "7", "pedestrian") + "]\n  },\n  \"visa_extra_results\": {\"" +
      w.samples[1] + "\": [" + TrackBox(w.samples[1], "x", "traffic_cone") + "]},\n  " + kMeta +
      ",\n  \"extra\": [1]\n}\n";
  StatusOr<Submission> first =
      ReadSubmission(Write(w, "in.json", text), SubmissionKind::kTracking, *w.ds);
  ASSERT_TRUE(first.ok()) << first.status().ToString();
  const std::string path = w.root + "/out.json";
  ASSERT_TRUE(WriteSubmission(*first, *w.ds, path).ok());
  StatusOr<Submission> second = ReadSubmission(path, SubmissionKind::kTracking, *w.ds);
  ASSERT_TRUE(second.ok()) << second.status().ToString();
  const std::string again = w.root + "/again.json";
  ASSERT_TRUE(WriteSubmission(*second, *w.ds, again).ok());
  std::ifstream a(path), b(again);
  const std::string ta((std::istreambuf_iterator<char>(a)), {});
  const std::string tb((std::istreambuf_iterator<char>(b)), {});
  EXPECT_EQ(ta, tb);
  EXPECT_EQ(ta, SubmissionText(*first, *w.ds));
  // Values survive exactly (shortest round-trip numbers).
  EXPECT_EQ(second->samples[0].boxes[0].rotation[3], 0.7071067811865475);
  EXPECT_EQ(second->samples[0].boxes[0].velocity[1], -2e-05);
  EXPECT_NE(ta.find("\"tracking_id\":\"7\""), std::string::npos);

  // Detection files too.
  const std::string det =
      "{" + kMeta + ", \"results\": {\"" + w.samples[0] + "\": [" + DetBox(w.samples[0]) + "]}}";
  StatusOr<Submission> d =
      ReadSubmission(Write(w, "d.json", det), SubmissionKind::kDetection, *w.ds);
  ASSERT_TRUE(d.ok()) << d.status().ToString();
  const std::string dt = SubmissionText(*d, *w.ds);
  StatusOr<Submission> d2 =
      ReadSubmission(Write(w, "d2.json", dt), SubmissionKind::kDetection, *w.ds);
  ASSERT_TRUE(d2.ok()) << d2.status().ToString();
  EXPECT_EQ(SubmissionText(*d2, *w.ds), dt);
}

struct Bad {
  const char* name;
  std::string text;
  std::string expected;  // a part of the message
  int line = 0;          // when the message must name this line
};

TEST(Submission, RefusesBadFilesNamingTheRecordFieldAndLine) {
  World w = MakeWorld();
  const std::string t0 = w.samples[0];
  auto det = [&](const std::string& box) {
    return "{" + kMeta + ",\n\"results\": {\n\"" + t0 + "\": [\n" + box + "\n]}}";
  };
  std::string many = "{" + kMeta + ", \"results\": {\"" + t0 + "\": [";
  for (int i = 0; i <= kMaxBoxesPerSample; ++i) many += (i ? "," : "") + DetBox(t0);
  many += "]}}";
  std::string deep = "1";
  for (int i = 0; i < 40; ++i) deep = "[" + deep + "]";
  const std::string unknown = "0123456789abcdef0123456789abcdef";
  const Bad cases[] = {
      {"unknown sample", "{" + kMeta + ",\n\"results\": {\"" + unknown + "\": []}}",
       "sample token '" + unknown + "' is not in the sample table", 2},
      {"not a token", "{" + kMeta + ", \"results\": {\"abc\": []}}", "is not a sample token"},
      {"class", det(DetBox(t0, "", "van")),
       "results['" + t0 + "'][0].detection_name: 'van' is not a class", 4},
      {"typo suggestion", det(DetBox(t0, "", "pedestrain")), "did you mean 'pedestrian'"},
      {"score", det(DetBox(t0, "", "car", "1.5")), "detection_score is 1.500000, outside [0, 1]"},
      {"negative score", det(DetBox(t0, "", "car", "-0.1")), "outside [0, 1]"},
      {"quaternion",
       det("{\"sample_token\": \"" + t0 +
           "\", \"translation\": [1,2,3], \"size\": [1,1,1], \"rotation\": [1, 1, 0, 0], "
           "\"velocity\": [0,0], \"detection_name\": \"car\", \"detection_score\": 0.5, "
           "\"attribute_name\": \"\"}"),
       "[0].rotation: not a unit quaternion (norm 1.414214", 4},
      {"short array",
       det("{\"sample_token\": \"" + t0 + "\", \"translation\": [1,2], \"size\": [1,1,1]}"),
       "[0].translation has 2 elements; it needs 3"},
      {"long array", det("{\"translation\": [1,2,3,4]}"), "translation has more than 3 elements"},
      {"string in array", det("{\"velocity\": [1,\"2\"]}"), "velocity must hold numbers only"},
      {"missing velocity",
       det("{\"sample_token\": \"" + t0 +
           "\", \"translation\": [1,2,3], \"size\": [1,1,1], \"rotation\": [1,0,0,0], "
           "\"detection_name\": \"car\", \"detection_score\": 0.5, \"attribute_name\": \"\"}"),
       "[0]: no field velocity"},
      {"missing attribute",
       det("{\"sample_token\": \"" + t0 +
           "\", \"translation\": [1,2,3], \"size\": [1,1,1], \"rotation\": [1,0,0,0], "
           "\"velocity\": [0,0], \"detection_name\": \"car\", \"detection_score\": 0.5}"),
       "no field attribute_name (the devkit needs it"},
      {"attribute", det("{\"attribute_name\": \"vehicle.flying\"}"),
       "'vehicle.flying' is not an attribute"},
      {"zero size",
       det("{\"sample_token\": \"" + t0 +
           "\", \"translation\": [1,2,3], \"size\": [1,0,1], \"rotation\": [1,0,0,0], "
           "\"velocity\": [0,0], \"detection_name\": \"car\", \"detection_score\": 0.5, "
           "\"attribute_name\": \"\"}"),
       ".size: every extent must be > 0"},
      {"token mismatch", det(DetBox(w.samples[1])),
       "sample_token is '" + w.samples[1] + "', not the key"},
      {"duplicate sample", "{" + kMeta + ", \"results\": {\"" + t0 + "\": [], \"" + t0 + "\": []}}",
       "results: sample '" + t0 + "' twice"},
      {"duplicate field", det("{\"size\": [1,1,1], \"size\": [1,1,1]}"), "[0].size twice"},
      {"too many boxes", many, "more than 500 boxes"},
      {"not json", "{" + kMeta + ",\n\"results\": {\n\"" + t0 + "\": [nul]}}",
       "not valid JSON: parse error at line 3"},
      {"NaN", det("{\"translation\": [NaN, 1, 2]}"), "not valid JSON"},
      {"infinite", det("{\"translation\": [1e999, 1, 2]}"),
       "not valid JSON: number overflow parsing '1e999'", 4},
      {"array at top", "[1, 2]", "a submission is an object"},
      {"scalar at top", "17", "a submission is an object"},
      {"no results", "{" + kMeta + "}", "no field 'results'"},
      {"no meta", "{\"results\": {}}", "no field 'meta'"},
      {"meta object", "{\"meta\": {\"a\": {}}, \"results\": {}}", "meta.a must be a scalar"},
      {"deep unknown", "{" + kMeta + ", \"results\": {}, \"x\": " + deep + "}",
       "nested deeper than 32"},
      {"huge string",
       "{" + kMeta + ", \"results\": {}, \"x\": \"" + std::string(3 << 20, 'a') + "\"}",
       "longer than 1048576 bytes"},
      {"boxes not array", "{" + kMeta + ", \"results\": {\"" + t0 + "\": {}}}",
       "must be an array of boxes"},
      {"trailing data", "{" + kMeta + ", \"results\": {}}" + std::string(2 << 20, ' ') + "x",
       "bytes after the submission's object"},
  };
  for (const Bad& c : cases) {
    SCOPED_TRACE(c.name);
    StatusOr<Submission> s =
        ReadSubmission(Write(w, "bad.json", c.text), SubmissionKind::kDetection, *w.ds);
    ASSERT_FALSE(s.ok());
    EXPECT_EQ(s.status().code(), StatusCode::kInvalidArgument);
    EXPECT_NE(s.status().message().find(c.expected), std::string::npos) << s.status().message();
    if (c.line > 0) {
      EXPECT_NE(s.status().message().find("bad.json:" + std::to_string(c.line) + ": "),
                std::string::npos)
          << s.status().message();
    }
  }
}

TEST(Submission, RefusesBadTrackingFiles) {
  World w = MakeWorld();
  const std::string t0 = w.samples[0];
  const Bad cases[] = {
      {"barrier in results",
       "{" + kMeta + ", \"results\": {\"" + t0 + "\": [" + TrackBox(t0, "1", "barrier") + "]}}",
       "outside the tracking benchmark's seven classes"},
      {"car in extra",
       "{" + kMeta + ", \"results\": {}, \"visa_extra_results\": {\"" + t0 + "\": [" +
           TrackBox(t0, "1", "car") + "]}}",
       "its boxes belong under results"},
      {"same id twice",
       "{" + kMeta + ", \"results\": {\"" + t0 + "\": [" + TrackBox(t0, "1", "car") + "," +
           TrackBox(t0, "1", "bus") + "]}}",
       "tracking_id '1' on two boxes"},
      {"empty id",
       "{" + kMeta + ", \"results\": {\"" + t0 + "\": [" + TrackBox(t0, "", "car") + "]}}",
       "tracking_id must be 1..64 bytes"},
      {"detection fields", "{" + kMeta + ", \"results\": {\"" + t0 + "\": [" + DetBox(t0) + "]}}",
       "no field tracking_name"},
  };
  for (const Bad& c : cases) {
    SCOPED_TRACE(c.name);
    StatusOr<Submission> s =
        ReadSubmission(Write(w, "bad.json", c.text), SubmissionKind::kTracking, *w.ds);
    ASSERT_FALSE(s.ok());
    EXPECT_NE(s.status().message().find(c.expected), std::string::npos) << s.status().message();
  }
}

TEST(Submission, ReportsTheMiBRead) {
  World w = MakeWorld();
  std::string text = "{" + kMeta + ", \"results\": {\"" + w.samples[0] + "\": [";
  for (int i = 0; i < 400; ++i) text += (i ? "," : "") + DetBox(w.samples[0]);
  text += "]}";
  for (const char* key : {"a", "b", "c"}) {  // keys the format does not have: > 2 MiB
    text += std::string(", \"") + key + "\": \"" + std::string(900 << 10, ' ') + "\"";
  }
  text += "}";
  visa::testing::CountingJob job;
  StatusOr<Submission> s =
      ReadSubmission(Write(w, "big.json", text), SubmissionKind::kDetection, *w.ds, &job);
  ASSERT_TRUE(s.ok()) << s.status().ToString();
  EXPECT_EQ(job.total(), static_cast<int64_t>(text.size() >> 20));
  EXPECT_EQ(job.done(), job.total());
}

TEST(Submission, RefusesAMissingFileAndAFifo) {
  World w = MakeWorld();
  StatusOr<Submission> s = ReadSubmission(w.root + "/none.json", SubmissionKind::kDetection, *w.ds);
  EXPECT_EQ(s.status().code(), StatusCode::kNotFound);
  const std::string fifo = w.root + "/fifo";
  ASSERT_EQ(mkfifo(fifo.c_str(), 0600), 0);
  s = ReadSubmission(fifo, SubmissionKind::kDetection, *w.ds);
  EXPECT_EQ(s.status().code(), StatusCode::kInvalidArgument);
  EXPECT_NE(s.status().message().find("not a regular file"), std::string::npos);
}

}  // namespace
}  // namespace visa::tracks

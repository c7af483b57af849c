// `visa track` as a user runs it: a generated dataset, a detections file made of its ground
// truth, the tracking file it writes (read back with the project's reader and checked against
// the devkit's rules), determinism, and bad input refused with the line and field.
#include <gtest/gtest.h>

#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <set>

#include "extract/manifest.h"
#include "nuscenes/reader.h"
#include "nuscenes/splits.h"
#include "tests/service_harness.h"
#include "tests/tooling/sim_process.h"
#include "tests/tooling/subprocess.h"
#include "tracks/submission.h"
#include "tracks/tracked_dataset.h"

namespace {

using visa::testing::MakeTempDir;
using visa::testing::ReadFile;
using visa::testing::RunProcess;
namespace nus = visa::nuscenes;
namespace trk = visa::tracks;

struct Generated {
  std::string root;
  std::unique_ptr<nus::Dataset> val;  // the val scenes
};

Generated Generate() {
  Generated g;
  g.root = MakeTempDir("e2e-track");
  auto r = RunProcess({GEN_BIN, "--out", g.root, "--scenes", "3", "--val-scenes", "2",
                       "--samples-per-scene", "6", "--seed", "4", "--no-occupancy"});
  EXPECT_EQ(r.exit_code, 0) << r.err;
  nus::LoadOptions lo(g.root, "v1.0-trainval");
  lo.scene_names = *nus::SplitScenes("val", "v1.0-trainval");
  lo.skip_missing_scenes = true;
  auto ds = nus::LoadDataset(lo);
  EXPECT_TRUE(ds.ok()) << ds.status().ToString();
  g.val = std::move(*ds);
  return g;
}

// Perfect detections: every audited ground-truth box of the val scenes, with the devkit's
// velocity (centre difference over the neighbours in the track).
trk::Submission GroundTruthDetections(const nus::Dataset& ds) {
  trk::Submission s;
  s.kind = trk::SubmissionKind::kDetection;
  s.meta = {{"use_camera", "true"}, {"use_lidar", "false"}};
  for (size_t i = 0; i < ds.samples().size(); ++i) {
    trk::SampleBoxes sb{static_cast<int>(i), {}};
    for (int a : ds.sample(i).annotations) {
      const nus::Annotation& ann = ds.annotation(a);
      const auto c = ds.CategoryOf(a).object_class;
      if (!c) continue;
      trk::SubmissionBox b;
      b.translation = {ann.translation.x(), ann.translation.y(), ann.translation.z()};
      b.size = {ann.size.x(), ann.size.y(), ann.size.z()};
      b.rotation = {ann.rotation.w(), ann.rotation.x(), ann.rotation.y(), ann.rotation.z()};
      const int p = ann.prev >= 0 ? ann.prev : a, n = ann.next >= 0 ? ann.next : a;
      const double dt = (ds.sample(ds.annotation(n).sample).timestamp -
                         ds.sample(ds.annotation(p).sample).timestamp) *
                        1e-6;
      if (dt > 0) {
        const Eigen::Vector3d v =
            (ds.annotation(n).translation - ds.annotation(p).translation) / dt;
        b.velocity = {v.x(), v.y()};
      }
      b.object_class = *c;
      b.score = 0.9;
      sb.boxes.push_back(b);
    }
    s.samples.push_back(std::move(sb));
  }
  return s;
}

// Writes the perfect detections of the val split to <dir>/results.json and tracks them with
// `visa track` into <dir>/tracks.json; returns that path ("" after a failure, reported).
std::string TrackGroundTruth(const Generated& g, const std::string& dir) {
  const std::string det = dir + "/results.json", tracks = dir + "/tracks.json";
  EXPECT_TRUE(trk::WriteSubmission(GroundTruthDetections(*g.val), *g.val, det).ok());
  auto r = RunProcess({VISA_BIN, "track", "--dataroot", g.root, "--split", "val", "--detections",
                       det, "--out", tracks});
  EXPECT_EQ(r.exit_code, 0) << r.err;
  return r.exit_code == 0 ? tracks : "";
}

TEST(TrackE2e, TracksGroundTruthDetectionsIntoAboutOneTrackPerInstance) {
  Generated g = Generate();
  const std::string dir = MakeTempDir("e2e-track-out");
  const std::string det = dir + "/results.json", out = dir + "/tracks.json";
  ASSERT_TRUE(trk::WriteSubmission(GroundTruthDetections(*g.val), *g.val, det).ok());
  auto r = RunProcess({VISA_BIN, "track", "--dataroot", g.root, "--split", "val", "--detections",
                       det, "--out", out});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.err.find("track: "), std::string::npos);  // the progress bar's lines
  EXPECT_NE(r.out.find(" tracks, "), std::string::npos) << r.out;

  auto tracked = trk::ReadSubmission(out, trk::SubmissionKind::kTracking, *g.val);
  ASSERT_TRUE(tracked.ok()) << tracked.status().ToString();
  // Every sample of the split is listed (the devkit's evaluation asserts it).
  EXPECT_EQ(tracked->samples.size(), g.val->samples().size());
  // One track per instance, one instance per track: matched by position.
  std::map<int, std::set<int32_t>> ids_of_instance;
  std::map<int32_t, std::set<int>> instances_of_id;
  int64_t boxes = 0;
  for (const trk::SampleBoxes& sb : tracked->samples) {
    for (const trk::SubmissionBox& b : sb.boxes) {
      ++boxes;
      for (int a : g.val->sample(sb.sample).annotations) {
        const nus::Annotation& ann = g.val->annotation(a);
        if (ann.translation.x() == b.translation[0] && ann.translation.y() == b.translation[1]) {
          ids_of_instance[ann.instance].insert(b.track);
          instances_of_id[b.track].insert(ann.instance);
        }
      }
    }
  }
  ASSERT_GT(boxes, 100);
  EXPECT_EQ(boxes, GroundTruthDetections(*g.val).BoxCount());  // every detection is tracked
  // Greedy association in detection order is not perfect even on perfect boxes (two cars of
  // crossing paths within the 4 m gate, a track kept alive taking a newcomer), but close.
  size_t split = 0, merged = 0;
  for (const auto& [instance, ids] : ids_of_instance) split += ids.size() > 1;
  for (const auto& [id, instances] : instances_of_id) merged += instances.size() > 1;
  EXPECT_GT(ids_of_instance.size(), 50u);
  EXPECT_LE(split * 20, ids_of_instance.size()) << split << " instances with two ids";
  EXPECT_LE(merged * 20, instances_of_id.size()) << merged << " ids on two instances";

  // The devkit's rules on the raw file: results holds only the seven tracking classes, every
  // box has the TrackingBox fields; the other three classes are under visa_extra_results.
  const nlohmann::json j = nlohmann::json::parse(ReadFile(out));
  const std::set<std::string> seven = {"bicycle",    "bus",     "car",  "motorcycle",
                                       "pedestrian", "trailer", "truck"};
  ASSERT_TRUE(j.contains("meta"));
  EXPECT_EQ(j["meta"]["use_camera"], true);
  std::set<std::string> extra_classes;
  for (const auto& [token, list] : j["results"].items()) {
    for (const auto& box : list) {
      EXPECT_TRUE(seven.count(box["tracking_name"].get<std::string>())) << box.dump();
      EXPECT_EQ(box["sample_token"], token);
      EXPECT_EQ(box["translation"].size(), 3u);
      EXPECT_EQ(box["rotation"].size(), 4u);
      EXPECT_EQ(box["velocity"].size(), 2u);
      EXPECT_TRUE(box["tracking_id"].is_string());
      EXPECT_TRUE(box["tracking_score"].is_number_float());
    }
  }
  for (const auto& [token, list] : j["visa_extra_results"].items()) {
    for (const auto& box : list) extra_classes.insert(box["tracking_name"].get<std::string>());
  }
  EXPECT_FALSE(extra_classes.empty());  // the generator places barriers and cones
  for (const std::string& c : extra_classes) EXPECT_FALSE(seven.count(c)) << c;

  // Deterministic, byte for byte.
  const std::string again = dir + "/again.json";
  ASSERT_EQ(RunProcess({VISA_BIN, "track", "--dataroot", g.root, "--split", "val", "--detections",
                        det, "--out", again})
                .exit_code,
            0);
  EXPECT_EQ(ReadFile(again), ReadFile(out));
}

TEST(TrackE2e, ExtractsOneCropPerTrackWithNamespacedKeys) {
  Generated g = Generate();
  const std::string dir = MakeTempDir("e2e-track-extract");
  const std::string tracks = TrackGroundTruth(g, dir);
  ASSERT_FALSE(tracks.empty());
  const std::string out = dir + "/crops", gt_out = dir + "/gt";
  auto r = RunProcess({VISA_BIN, "extract", "--dataroot", g.root, "--split", "val", "--tracks",
                       tracks, "--views", "2", "--out", out});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.err.find("tracked boxes"), std::string::npos) << r.err;
  auto m = visa::extract::ReadManifest(out + "/manifest.jsonl");
  ASSERT_TRUE(m.ok()) << m.status().ToString();
  ASSERT_GT(m->size(), 20u);
  std::set<std::string> objects;
  bool second_views = false;
  for (const auto& c : *m) {
    EXPECT_TRUE(trk::IsTrackKey(c.audit_key)) << c.audit_key;
    EXPECT_TRUE(trk::IsTrackKey(c.instance_token)) << c.instance_token;
    EXPECT_EQ(c.category_name.rfind("tracker.", 0), 0u) << c.category_name;
    ASSERT_TRUE(c.annotation_class.has_value());
    EXPECT_EQ(c.category_name,
              "tracker." + std::string(visa::ObjectClassName(*c.annotation_class)));
    if (c.view_rank == 0) objects.insert(c.audit_key);
    second_views |= c.view_rank == 1;
    EXPECT_TRUE(std::filesystem::exists(out + "/" + c.image_path));
  }
  EXPECT_TRUE(second_views);
  // The same selection over the annotations: as many objects (perfect tracks), no key shared.
  ASSERT_EQ(RunProcess({VISA_BIN, "extract", "--dataroot", g.root, "--split", "val", "--views", "2",
                        "--out", gt_out})
                .exit_code,
            0);
  auto gt = visa::extract::ReadManifest(gt_out + "/manifest.jsonl");
  ASSERT_TRUE(gt.ok());
  std::set<std::string> gt_objects;
  for (const auto& c : *gt) {
    EXPECT_FALSE(objects.count(c.audit_key));
    if (c.view_rank == 0) gt_objects.insert(c.audit_key);
  }
  EXPECT_NEAR(static_cast<double>(objects.size()), static_cast<double>(gt_objects.size()),
              0.05 * gt_objects.size());
  // A directory of tracked crops does not take annotation crops (and says why).
  auto mixed = RunProcess(
      {VISA_BIN, "extract", "--dataroot", g.root, "--split", "val", "--views", "2", "--out", out});
  EXPECT_EQ(mixed.exit_code, 1);
  EXPECT_NE(mixed.err.find("--tracks"), std::string::npos) << mixed.err;
}

// Tracked crops through the audit, the bank and gRPC: `visa audit` against the simulator, then
// a real `visa serve` on that bank answers BatchGetAudits for every track key.
TEST(TrackE2e, TrackedAuditsAreServedOverGrpcUnderTheirTrackKeys) {
  Generated g = Generate();
  const std::string dir = MakeTempDir("e2e-track-grpc");
  const std::string tracks = TrackGroundTruth(g, dir);
  ASSERT_FALSE(tracks.empty());
  ASSERT_EQ(RunProcess({VISA_BIN, "extract", "--dataroot", g.root, "--split", "val", "--tracks",
                        tracks, "--out", dir + "/crops"})
                .exit_code,
            0);
  auto m = visa::extract::ReadManifest(dir + "/crops/manifest.jsonl");
  ASSERT_TRUE(m.ok() && !m->empty());
  auto sim = visa::testing::SimProcess::Start(VISA_SIM_BIN, {}, 3);
  ASSERT_TRUE(sim.ok()) << sim.error();
  auto audit = RunProcess({VISA_BIN, "audit", "--manifest", dir + "/crops/manifest.jsonl", "--vlm",
                           sim.base_url(), "--bank", dir + "/bank", "--bank-shards", "1"});
  ASSERT_EQ(audit.exit_code, 0) << audit.err;
  visa::testing::ServerProcess server = visa::testing::ServerProcess::Start(dir);
  auto client = server.Client(visa::testing::TestRole::kReader);
  std::vector<std::string> keys;
  for (const auto& c : *m) keys.push_back(c.audit_key);
  auto batch = client->BatchGetAudits(keys);
  ASSERT_TRUE(batch.ok()) << batch.status().ToString();
  EXPECT_TRUE(batch->missing.empty()) << batch->missing.size() << " missing";
  ASSERT_EQ(batch->found.size(), keys.size());
  for (const visa::AuditRecord& r : batch->found) {
    EXPECT_TRUE(trk::IsTrackKey(r.key())) << r.key();
    EXPECT_EQ(r.crop.category_name.rfind("tracker.", 0), 0u) << r.crop.category_name;
  }
}

TEST(TrackE2e, RefusesBadInputNamingLineAndField) {
  Generated g = Generate();
  const std::string dir = MakeTempDir("e2e-track-bad");
  const std::string token = g.val->sample(0).token.Hex();
  const std::string det = dir + "/results.json";
  std::ofstream(det) << "{\"meta\": {},\n\"results\": {\n\"" << token << "\": [\n"
                     << "{\"sample_token\": \"" << token
                     << "\", \"translation\": [1, 2, 3], \"size\": [1, 1, 1], \"rotation\": "
                        "[0.5, 0, 0, 0], \"velocity\": [0, 0], \"detection_name\": \"car\", "
                        "\"detection_score\": 0.5, \"attribute_name\": \"\"}]}}\n";
  auto r = RunProcess({VISA_BIN, "track", "--dataroot", g.root, "--split", "val", "--detections",
                       det, "--out", dir + "/t.json"});
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("results.json:4: results['" + token + "'][0].rotation: not a unit"),
            std::string::npos)
      << r.err;
  EXPECT_FALSE(std::filesystem::exists(dir + "/t.json"));
  // A file of the train split against the val tables: the unknown token is named.
  auto wrong = RunProcess({VISA_BIN, "track", "--dataroot", g.root, "--split", "train",
                           "--detections", det, "--out", dir + "/t.json"});
  EXPECT_EQ(wrong.exit_code, 1);
  EXPECT_NE(wrong.err.find("is not in the sample table"), std::string::npos) << wrong.err;
  auto flag = RunProcess({VISA_BIN, "track", "--dataroot", g.root, "--detections", det, "--out",
                          dir + "/t.json", "--gates", "cars=3"});
  EXPECT_EQ(flag.exit_code, 2);
  EXPECT_NE(flag.err.find("did you mean 'car'"), std::string::npos) << flag.err;
}

}  // namespace

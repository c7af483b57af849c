// Writes the seed corpora of the fuzz targets that need structured or binary seeds, from the
// project's own writers, so that the seeds are real-looking inputs of today's formats:
//   nuscenes_reader/  a dataset of one scene (TablesBuilder), its tables joined by NUL bytes
//   npy/              Occ3D labels.npz (semantics + masks), SurroundOcc sparse rows, a 1-D array
//   service_request/  one request per RPC (byte 0: RPC and caller, see service_request_fuzzer.cc)
// Run from the source tree after a change of those formats:
//   build/tests/make_fuzz_seeds tests/fuzz/corpus
#include <filesystem>
#include <fstream>
#include <iostream>
#include <string>

#include "core/record_json.h"
#include "core/shard.h"
#include "grpc/health/v1/health.pb.h"
#include "proto_convert/proto_convert.h"
#include "storage/sample_records.h"
#include "tests/tooling/hostile_images.h"
#include "sim/nuscenes_tables.h"
#include "sim/painted_crop.h"
#include "tests/tooling/subprocess.h"
#include "trainer/npy.h"
#include "trainer/occupancy_labels.h"
#include "visa/v1/audit_service.pb.h"
#include "visa/v1/version.pb.h"

namespace fs = std::filesystem;
using namespace visa;

namespace {

void Write(const fs::path& p, const std::string& bytes) {
  fs::create_directories(p.parent_path());
  std::ofstream(p, std::ios::binary | std::ios::trunc) << bytes;
}

int NuscenesSeeds(const fs::path& out) {
  const std::string root = testing::MakeTempDir("fuzz_seeds");
  visa::sim::TablesBuilder b(11);
  b.SetRig(visa::sim::RealCameraRig(), visa::sim::RealLidarPose());
  std::string scene = b.AddScene("scene-0061");
  std::string car = b.AddInstance("vehicle.car");
  std::string ped = b.AddInstance("human.pedestrian.adult");
  for (int i = 0; i < 2; ++i) {
    nuscenes::Pose ego;
    ego.translation = {411.3 + 4 * i, 1180.9, 0};
    std::string s = b.AddSample(scene, 1532402927647951 + 500000 * i, ego);
    nuscenes::Box3D box;
    box.center = {418.0 + 4 * i, 1182.0, 0.8};
    box.size = {1.9, 4.6, 1.6};
    b.AddAnnotation(s, car, box, 41 - i, "4");
    box.center = {414.0, 1176.0 + i, 0.9};
    box.size = {0.6, 0.7, 1.8};
    b.AddAnnotation(s, ped, box, 7, "2");
  }
  if (Status st = b.Write(root, "v1.0-fuzz"); !st.ok()) {
    std::cerr << st.ToString() << "\n";
    return 1;
  }
  const char* tables[] = {"category", "sensor",   "calibrated_sensor",
                          "scene",    "sample",   "sample_data",
                          "ego_pose", "instance", "sample_annotation"};
  std::string all;
  for (const char* t : tables) {
    if (!all.empty()) all += '\0';
    all += testing::ReadFile(root + "/v1.0-fuzz/" + t + ".json");
  }
  Write(out / "nuscenes_reader" / "one_scene", all);
  // The same with the annotations cut short (an interrupted download).
  Write(out / "nuscenes_reader" / "truncated_annotations", all.substr(0, all.size() - 200));
  fs::remove_all(root);
  return 0;
}

int NpySeeds(const fs::path& out) {
  std::string sem(200 * 200 * 16, '\x11'), lidar(sem.size(), '\0'), cam(sem.size(), '\0');
  for (int x = 90; x < 100; ++x) {
    for (int y = 95; y < 105; ++y) {
      for (int z = 0; z < 4; ++z) {
        size_t i = (static_cast<size_t>(x) * 200 + y) * 16 + z;
        sem[i] = 4;  // car
        lidar[i] = cam[i] = 1;
      }
    }
  }
  const std::vector<int64_t> shape = {200, 200, 16};
  const fs::path npz = out / "npy" / "occ3d_labels.npz";
  fs::create_directories(npz.parent_path());
  Status st =
      trainer::WriteNpz(npz.string(), {{"semantics", trainer::EncodeNpy("|u1", shape, sem)},
                                       {"mask_lidar", trainer::EncodeNpy("|u1", shape, lidar)},
                                       {"mask_camera", trainer::EncodeNpy("|u1", shape, cam)}});
  if (!st.ok()) {
    std::cerr << st.ToString() << "\n";
    return 1;
  }
  std::string rows;
  for (int64_t r = 0; r < 12; ++r) {
    int64_t v[4] = {100 + r, 98, 3, r % 2 ? 4 : 11};
    rows.append(reinterpret_cast<const char*>(v), sizeof v);
  }
  Write(out / "npy" / "surroundocc_sparse.npy", trainer::EncodeNpy("<i8", {12, 4}, rows));
  Write(out / "npy" / "small_u2.npy",
        trainer::EncodeNpy("<u2", {3}, std::string("\x01\0\x02\0\x11\0", 6)));
  return 0;
}

void Request(const fs::path& out, const char* name, int rpc, int caller,
             const google::protobuf::Message& m) {
  std::string bytes(1, static_cast<char>(rpc | (caller << 4)));
  bytes += m.SerializeAsString();
  Write(out / "service_request" / name, bytes);
}

int ServiceSeeds(const fs::path& out) {
  enum { kReader = 1, kWriter = 2, kAdmin = 3 };
  const std::string key = storage::SampleAudit(7, 3).crop.audit_key;  // stored in the fuzz bank
  v1::Crop crop;
  CropRecord rec = storage::SampleCrop(9, 1);
  visa::sim::CropSpec spec;
  spec.cls = rec.annotation_class.value_or(ObjectClass::kCar);
  spec.width = 48;
  spec.height = 40;
  spec.seed = 5;
  std::string jpeg = visa::sim::PaintCropJpeg(spec);
  rec.image_hash = Hex64(Fnv1a64(jpeg));
  rec.crop_width = 48;
  rec.crop_height = 40;
  proto_convert::ToProto(rec, crop.mutable_record());
  crop.set_image(jpeg);
  Request(out, "submit_crop", 0, kWriter, crop);
  // Hostile images the intake refuses (tests/tooling/hostile_images.h): the scan bomb as found,
  // well-formed scans past the scan limit, a header that claims more than its data.
  const std::pair<const char*, std::string> hostile[] = {
      {"submit_scan_bomb", testing::EmptyScanBomb(3000)},
      {"submit_many_scans", testing::ManyScanJpeg(120, 1024)},
      {"submit_claims_4096", testing::JpegClaimingSize(jpeg, 4096, 4096)},
  };
  for (const auto& [name, image] : hostile) {
    v1::Crop bad = crop;
    bad.mutable_record()->set_audit_key(std::string("fuzz-") + name);
    bad.mutable_record()->set_image_hash("");
    bad.mutable_record()->set_crop_width(0);
    bad.mutable_record()->set_crop_height(0);
    bad.set_image(image);
    Request(out, name, 0, kWriter, bad);
  }
  // A PNG crop, accepted as a JPEG is.
  {
    v1::Crop png = crop;
    std::string bytes = testing::Png16Rgba(40, 30);
    png.mutable_record()->set_audit_key("fuzz-submit-png");
    png.mutable_record()->set_image_hash(Hex64(Fnv1a64(bytes)));
    png.mutable_record()->set_crop_width(40);
    png.mutable_record()->set_crop_height(30);
    png.set_image(bytes);
    Request(out, "submit_png", 0, kWriter, png);
  }
  Request(out, "get_progress", 1, kReader, v1::GetProgressRequest());
  v1::WatchProgressRequest watch;
  watch.set_interval_ms(100);
  Request(out, "watch_progress", 2, kReader, watch);
  v1::GetAuditRequest get;
  get.set_audit_key(key);
  Request(out, "get_audit", 3, kReader, get);
  // Found by CI's fuzz run: a key that spells another caller's token comes back in NOT_FOUND.
  get.set_audit_key("0fuzz-writer-token-5a6b7c8d9c4d1");
  Request(out, "get_audit_key_spells_token", 3, kReader, get);
  v1::BatchGetAuditsRequest batch;
  batch.add_audit_keys(key);
  batch.add_audit_keys(storage::SampleAudit(7, 9).crop.audit_key);
  batch.add_audit_keys("absent-key");
  Request(out, "batch_get_audits", 4, kReader, batch);
  v1::ListAuditsRequest list;
  list.set_page_size(8);
  list.set_limit(20);
  list.set_scene_token(storage::SampleAudit(7, 3).crop.scene_token);
  Request(out, "list_audits", 5, kReader, list);
  Request(out, "get_stats", 6, kReader, v1::GetStatsRequest());
  Request(out, "pause", 7, kAdmin, v1::PauseRequest());
  Request(out, "resume", 8, kAdmin, v1::ResumeRequest());
  Request(out, "retry_failed", 9, kAdmin, v1::RetryFailedRequest());
  grpc::health::v1::HealthCheckRequest health;
  health.set_service("visa.v1.AuditService");
  Request(out, "health_check", 10, kReader, health);
  Request(out, "health_watch", 11, kReader, health);
  Request(out, "get_version", 12, kReader, v1::GetVersionRequest());
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 2) {
    std::cerr << "usage: make_fuzz_seeds <corpus dir>\n";
    return 2;
  }
  const fs::path out = argv[1];
  return NuscenesSeeds(out) | NpySeeds(out) | ServiceSeeds(out);
}

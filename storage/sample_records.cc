#include "storage/sample_records.h"

#include "core/record_json.h"
#include "core/shard.h"

namespace visa::storage {
namespace {

uint64_t Mix(uint64_t x) {  // splitmix64
  x += 0x9e3779b97f4a7c15ULL;
  x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ULL;
  x = (x ^ (x >> 27)) * 0x94d049bb133111ebULL;
  return x ^ (x >> 31);
}

std::string Token(uint64_t a, uint64_t b) { return Hex64(Mix(a)) + Hex64(Mix(a ^ Mix(b))); }

double Unit(uint64_t h) { return static_cast<double>(h % 1000) / 1000.0; }

}  // namespace

CropRecord SampleCrop(uint64_t seed, int64_t i) {
  const uint64_t u = static_cast<uint64_t>(i);
  const int64_t sample = i / 20, scene = sample / 40;
  const uint64_t h = Mix(seed * 1000003 + u);
  CropRecord c;
  c.audit_key = Token(seed, u);
  c.instance_token = (i % 17 == 5) ? "" : c.audit_key;
  if (c.instance_token.empty()) {
    c.audit_key = FallbackAuditKey(Token(seed + 1, scene), static_cast<int>(sample % 40),
                                   static_cast<int>(i % 20));
  }
  c.annotation_token = Token(seed + 2, u);
  c.scene_token = Token(seed + 1, scene);
  c.scene_name = "scene-" + std::to_string(1000 + scene);
  c.sample_token = Token(seed + 3, sample);
  c.frame_index = static_cast<int>(sample % 40);
  c.box_index = static_cast<int>(i % 20);
  static const char* kCams[] = {"CAM_FRONT", "CAM_FRONT_LEFT", "CAM_FRONT_RIGHT",
                                "CAM_BACK",  "CAM_BACK_LEFT",  "CAM_BACK_RIGHT"};
  c.camera = kCams[h % 6];
  static const char* kCats[] = {"movable_object.barrier",
                                "vehicle.bicycle",
                                "vehicle.bus.rigid",
                                "vehicle.car",
                                "vehicle.construction",
                                "vehicle.motorcycle",
                                "human.pedestrian.adult",
                                "movable_object.trafficcone",
                                "vehicle.trailer",
                                "vehicle.truck",
                                "animal"};
  int cat = static_cast<int>((h >> 8) % 11);
  c.category_name = kCats[cat];
  if (cat < 10) c.annotation_class = ObjectClassAt(cat);
  double x0 = 100 + (h >> 16) % 1200, y0 = 200 + (h >> 24) % 500;
  c.tight_box = {x0 + 0.25, y0 + 0.5, x0 + 80.75, y0 + 60.125};
  c.padded_box = {x0 - 8, y0 - 8, x0 + 88.75, y0 + 68.125};
  c.depth = 5 + Unit(h >> 4) * 40;
  c.visibility_ratio = Unit(h >> 12);
  c.occluded = c.visibility_ratio < 0.3;
  c.lidar_points = static_cast<int>((h >> 20) % 400);
  c.visibility_token = std::to_string(1 + (h >> 28) % 4);
  c.source_width = 1600;
  c.source_height = 900;
  c.crop_width = 96;
  c.crop_height = 76;
  c.image_path = "crops/" + c.scene_token.substr(0, 8) + "/" + c.annotation_token + ".jpg";
  c.image_hash = Hex64(Fnv1a64(SampleJpeg(seed, i)));
  return c;
}

std::string SampleJpeg(uint64_t seed, int64_t i, size_t size) {
  std::string b(size < 8 ? 8 : size, '\0');
  uint64_t x = Mix(seed ^ 0x51ed27) + static_cast<uint64_t>(i);
  for (size_t k = 0; k < b.size(); ++k) {
    x = Mix(x);
    b[k] = static_cast<char>(x & 0xff);
  }
  b[0] = static_cast<char>(0xFF);
  b[1] = static_cast<char>(0xD8);
  b[2] = static_cast<char>(0xFF);  // SOI, then a marker: a JPEG by its signature
  b[b.size() - 2] = static_cast<char>(0xFF);
  b[b.size() - 1] = static_cast<char>(0xD9);
  return b;
}

namespace {

// The audit of `crop`, object `i`. `realistic`: the class agrees with the annotation about 85%
// of the time and about one answer in 41 is invalid; else the class always agrees and every
// answer parses.
AuditRecord MakeAudit(const CropRecord& crop, uint64_t seed, int64_t i, bool realistic) {
  const uint64_t h = Mix(seed * 7919 + static_cast<uint64_t>(i) * 31 + 1);
  AuditRecord r;
  r.crop = crop;
  ObjectClass gt = r.crop.annotation_class.value_or(ObjectClass::kCar);
  ObjectClass cls =
      !realistic || (h % 100) < 85 ? gt : ObjectClassAt(static_cast<int>((h >> 8) % 10));
  CanonicalAudit& a = r.audit;
  a.cls = cls;
  a.confidence = 0.05 + 0.9 * Unit(h >> 3);
  std::vector<Confusion> conf;
  for (int k = 0; k < static_cast<int>((h >> 40) % 4); ++k) {
    ObjectClass other = ObjectClassAt(static_cast<int>((h >> (44 + 4 * k)) % 10));
    bool dup = other == cls;
    for (const Confusion& c : conf) dup = dup || c.cls == other;
    if (!dup) conf.push_back({other, 0.1 + 0.05 * k});
  }
  a.confusions = conf;
  a.subtype = (h % 13 == 0) ? std::optional<std::string>() : std::string("sedan");
  std::array<bool, kNumAttributes> u{};
  for (int k = 0; k < kNumAttributes; ++k) u[k] = (h >> (k + 20)) & 1;
  if (h % 29 != 0) a.attributes = u;
  a.motion_likelihood = Unit(h >> 13);
  a.visibility = static_cast<Visibility>((h >> 17) % 3);
  a.reliability = Unit(h >> 23);
  a.reason = "Boxy body with four wheels and a windshield visible in the crop.";
  bool invalid = realistic && h % 41 == 0;
  r.status = invalid ? AuditStatus::kInvalid
                     : ((h % 7 == 0) ? AuditStatus::kRepaired : AuditStatus::kValid);
  if (r.status == AuditStatus::kRepaired) r.repairs = {"class_confidence 1.3 clipped"};
  if (invalid) {
    r.audit = CanonicalAudit{};
    r.error = "no JSON object in the answer";
  }
  // A typical answer is about 600 bytes of JSON.
  r.raw_response =
      "{\"nuScenes_class\": \"" + std::string(ObjectClassName(cls)) +
      "\", \"class_confidence\": 0.87, \"possible_confusions\": [{\"class\": \"truck\", "
      "\"confidence\": 0.1}], \"subtype\": \"sedan\", \"attributes\": {\"vehicle-like\": true, "
      "\"large vehicle\": false, \"long body\": false, \"box-shaped object\": true, "
      "\"two-wheeler\": false, \"vulnerable road user\": false, \"traffic-control object\": "
      "false, \"construction-like object\": false, \"static obstacle\": false, \"thin vertical "
      "object\": false}, \"motion_likelihood\": 0.4, \"visibility\": \"partial\", "
      "\"visual_reliability\": 0.8, \"reason\": \"Boxy body with four wheels and a windshield "
      "visible in the crop.\"}";
  r.raw_response.resize(600, ' ');
  r.finish_reason = "stop";
  r.model = "Qwen/Qwen3-VL-8B-Instruct";
  r.prompt_version = "visa-audit-v1";
  r.endpoint = "http://gpu-node-07:8000/v1";
  r.attempts = 1 + static_cast<int>(h % 3 == 0);
  r.latency_ms = 900 + static_cast<double>(h % 5000) / 7.0;
  r.prompt_tokens = 812;
  r.completion_tokens = 160 + static_cast<int>(h % 60);
  r.created_unix_ms = 1765000000000 + i * 10;
  r.completed_unix_ms = r.created_unix_ms + 5000 + static_cast<int64_t>(h % 1000);
  return r;
}

}  // namespace

AuditRecord SampleAudit(uint64_t seed, int64_t i) {
  return MakeAudit(SampleCrop(seed, i), seed, i, /*realistic=*/true);
}

AuditRecord SampleAudit(const CropRecord& crop, int64_t i) {
  return MakeAudit(crop, /*seed=*/0, i, /*realistic=*/false);
}

}  // namespace visa::storage

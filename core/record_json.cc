#include "core/record_json.h"

#include <cstdio>

#include "core/checked_number.h"
#include "core/view_key.h"

namespace visa {
namespace {

using nlohmann::json;

// Reads typed fields of one JSON object, remembering the first error with its field path.
class Reader {
 public:
  Reader(const json& j, std::string path) : j_(j), path_(std::move(path)) {
    if (!j_.is_object()) Fail("", "expected an object");
  }

  const Status& status() const { return status_; }
  bool ok() const { return status_.ok(); }

  void Str(const char* key, std::string* out) {
    const json* v = Find(key);
    if (v == nullptr) return;
    if (!v->is_string()) return Fail(key, "expected a string");
    *out = v->get<std::string>();
  }
  void Int(const char* key, int* out) {
    int64_t v = *out;
    Int64(key, &v);
    if (!ok()) return;
    std::optional<int> n = NarrowInt<int>(v);
    if (!n) return Fail(key, OutsideRangeText(std::to_string(v), INT32_MIN, INT32_MAX));
    *out = *n;
  }
  void Int64(const char* key, int64_t* out) {
    const json* v = Find(key);
    if (v == nullptr) return;
    if (!v->is_number_integer()) return Fail(key, "expected an integer");
    std::optional<int64_t> x = Int64OfJson(*v);  // an unsigned above INT64_MAX would wrap
    if (!x) return Fail(key, v->dump() + " is outside the 64-bit integer range");
    *out = *x;
  }
  void Double(const char* key, double* out) {
    const json* v = Find(key);
    if (v == nullptr) return;
    if (!v->is_number()) return Fail(key, "expected a number");
    *out = v->get<double>();
  }
  void Bool(const char* key, bool* out) {
    const json* v = Find(key);
    if (v == nullptr) return;
    if (!v->is_boolean()) return Fail(key, "expected true or false");
    *out = v->get<bool>();
  }
  void OptDouble(const char* key, std::optional<double>* out) {
    const json* v = Find(key);
    if (v == nullptr || v->is_null()) return out->reset();
    if (!v->is_number()) return Fail(key, "expected a number or null");
    *out = v->get<double>();
  }
  void OptStr(const char* key, std::optional<std::string>* out) {
    const json* v = Find(key);
    if (v == nullptr || v->is_null()) return out->reset();
    if (!v->is_string()) return Fail(key, "expected a string or null");
    *out = v->get<std::string>();
  }
  void Box(const char* key, Box2D* out) {
    const json* v = Find(key);
    if (v == nullptr) return;
    if (!v->is_array() || v->size() != 4) return Fail(key, "expected [x0, y0, x1, y1]");
    for (const json& e : *v) {
      if (!e.is_number()) return Fail(key, "expected four numbers");
    }
    *out = Box2D{(*v)[0].get<double>(), (*v)[1].get<double>(), (*v)[2].get<double>(),
                 (*v)[3].get<double>()};
  }
  // Optional object class: null or absent -> nullopt; an unknown name is an error.
  void OptClass(const char* key, std::optional<ObjectClass>* out) {
    std::optional<std::string> name;
    OptStr(key, &name);
    if (!ok() || !name) return out->reset();
    *out = ObjectClassFromName(*name);
    if (!*out) Fail(key, "unknown object class '" + *name + "'");
  }
  const json* Find(const char* key) {
    if (!ok()) return nullptr;
    auto it = j_.find(key);
    return it == j_.end() ? nullptr : &*it;
  }
  void Fail(std::string_view key, std::string why) {
    if (!ok()) return;
    std::string field = path_;
    if (!key.empty()) field += (field.empty() ? "" : ".") + std::string(key);
    status_ = Status::InvalidArgument((field.empty() ? std::string("record") : field) + ": " + why);
  }
  std::string Path(const char* key) const {
    return path_.empty() ? std::string(key) : path_ + "." + key;
  }

 private:
  const json& j_;
  std::string path_;
  Status status_;
};

json BoxToJson(const Box2D& b) { return json::array({b.x0, b.y0, b.x1, b.y1}); }

template <typename T>
json OptToJson(const std::optional<T>& v) {
  return v ? json(*v) : json(nullptr);
}

std::string Dump(const json& j) { return j.dump(-1, ' ', false, json::error_handler_t::replace); }

}  // namespace

std::string Hex64(uint64_t v) {
  char buf[17];
  std::snprintf(buf, sizeof buf, "%016llx", static_cast<unsigned long long>(v));
  return buf;
}

json CropRecordToJson(const CropRecord& c) {
  json j{
      {"audit_key", c.audit_key},
      {"instance_token", c.instance_token},
      {"annotation_token", c.annotation_token},
      {"scene_token", c.scene_token},
      {"scene_name", c.scene_name},
      {"sample_token", c.sample_token},
      {"frame_index", c.frame_index},
      {"box_index", c.box_index},
      {"camera", c.camera},
      {"category_name", c.category_name},
      {"annotation_class",
       c.annotation_class ? json(ObjectClassName(*c.annotation_class)) : json(nullptr)},
      {"tight_box", BoxToJson(c.tight_box)},
      {"padded_box", BoxToJson(c.padded_box)},
      {"depth", c.depth},
      {"visibility_ratio", c.visibility_ratio},
      {"occluded", c.occluded},
      {"lidar_points", c.lidar_points},
      {"visibility_token", c.visibility_token},
      {"source_width", c.source_width},
      {"source_height", c.source_height},
      {"crop_width", c.crop_width},
      {"crop_height", c.crop_height},
      {"image_path", c.image_path},
      {"image_hash", c.image_hash},
  };
  // Written only when set, so that a manifest of first views reads as before.
  if (c.view_rank != 0) {
    j["view_rank"] = c.view_rank;
    j["instance_key"] = c.instance_key;
  }
  if (c.priority != 0) j["priority"] = c.priority;
  return j;
}

StatusOr<CropRecord> CropRecordFromJson(const json& j) {
  CropRecord c;
  Reader r(j, "");
  r.Str("audit_key", &c.audit_key);
  if (r.ok() && c.audit_key.empty()) r.Fail("audit_key", "missing or empty");
  r.Str("instance_token", &c.instance_token);
  r.Str("annotation_token", &c.annotation_token);
  r.Str("scene_token", &c.scene_token);
  r.Str("scene_name", &c.scene_name);
  r.Str("sample_token", &c.sample_token);
  r.Int("frame_index", &c.frame_index);
  r.Int("box_index", &c.box_index);
  r.Str("camera", &c.camera);
  r.Str("category_name", &c.category_name);
  r.OptClass("annotation_class", &c.annotation_class);
  r.Box("tight_box", &c.tight_box);
  r.Box("padded_box", &c.padded_box);
  r.Double("depth", &c.depth);
  r.Double("visibility_ratio", &c.visibility_ratio);
  r.Bool("occluded", &c.occluded);
  r.Int("lidar_points", &c.lidar_points);
  r.Str("visibility_token", &c.visibility_token);
  r.Int("source_width", &c.source_width);
  r.Int("source_height", &c.source_height);
  r.Int("crop_width", &c.crop_width);
  r.Int("crop_height", &c.crop_height);
  r.Str("image_path", &c.image_path);
  r.Str("image_hash", &c.image_hash);
  r.Int("view_rank", &c.view_rank);
  r.Str("instance_key", &c.instance_key);
  r.Int("priority", &c.priority);
  if (!r.ok()) return r.status();
  VISA_RETURN_IF_ERROR(CheckViewFields(c));
  return c;
}

json CanonicalAuditToJson(const CanonicalAudit& a) {
  json confusions = nullptr;
  if (a.confusions) {
    confusions = json::array();
    for (const Confusion& c : *a.confusions) {
      confusions.push_back({{"class", ObjectClassName(c.cls)}, {"confidence", c.confidence}});
    }
  }
  json attributes = nullptr;
  if (a.attributes) {
    attributes = json::object();
    for (int i = 0; i < kNumAttributes; ++i) {
      attributes[std::string(AttributeKey(AttributeAt(i)))] = (*a.attributes)[i];
    }
  }
  return json{
      {"nuScenes_class", a.cls ? json(ObjectClassName(*a.cls)) : json(nullptr)},
      {"class_confidence", OptToJson(a.confidence)},
      {"possible_confusions", confusions},
      {"subtype", OptToJson(a.subtype)},
      {"attributes", attributes},
      {"motion_likelihood", OptToJson(a.motion_likelihood)},
      {"visibility", a.visibility ? json(VisibilityName(*a.visibility)) : json(nullptr)},
      {"visual_reliability", OptToJson(a.reliability)},
      {"reason", OptToJson(a.reason)},
  };
}

StatusOr<CanonicalAudit> CanonicalAuditFromJson(const json& j) {
  CanonicalAudit a;
  Reader r(j, "audit");
  r.OptClass("nuScenes_class", &a.cls);
  r.OptDouble("class_confidence", &a.confidence);
  if (const json* v = r.Find("possible_confusions"); v != nullptr && !v->is_null()) {
    if (!v->is_array()) {
      r.Fail("possible_confusions", "expected a list or null");
    } else {
      std::vector<Confusion> list;
      for (const json& e : *v) {
        Reader er(e, r.Path("possible_confusions"));
        std::optional<ObjectClass> cls;
        double conf = 0;
        er.OptClass("class", &cls);
        er.Double("confidence", &conf);
        if (er.ok() && !cls) er.Fail("class", "missing");
        if (!er.ok()) return er.status();
        list.push_back({*cls, conf});
      }
      a.confusions = std::move(list);
    }
  }
  r.OptStr("subtype", &a.subtype);
  if (const json* v = r.Find("attributes"); v != nullptr && !v->is_null()) {
    if (!v->is_object()) {
      r.Fail("attributes", "expected an object or null");
    } else {
      std::array<bool, kNumAttributes> u{};
      Reader ar(*v, r.Path("attributes"));
      for (int i = 0; i < kNumAttributes; ++i) {
        std::string key(AttributeKey(AttributeAt(i)));
        if (ar.Find(key.c_str()) == nullptr && ar.ok()) ar.Fail(key, "missing");
        ar.Bool(key.c_str(), &u[i]);
      }
      if (!ar.ok()) return ar.status();
      a.attributes = u;
    }
  }
  r.OptDouble("motion_likelihood", &a.motion_likelihood);
  std::optional<std::string> vis;
  r.OptStr("visibility", &vis);
  if (r.ok() && vis) {
    a.visibility = VisibilityFromName(*vis);
    if (!a.visibility) r.Fail("visibility", "unknown visibility '" + *vis + "'");
  }
  r.OptDouble("visual_reliability", &a.reliability);
  r.OptStr("reason", &a.reason);
  if (!r.ok()) return r.status();
  return a;
}

json AuditRecordToJson(const AuditRecord& r) {
  return json{
      {"audit_key", r.crop.audit_key},
      {"crop", CropRecordToJson(r.crop)},
      {"audit", CanonicalAuditToJson(r.audit)},
      {"status", AuditStatusName(r.status)},
      {"repairs", r.repairs},
      {"error", r.error},
      {"raw_response", r.raw_response},
      {"finish_reason", r.finish_reason},
      {"model", r.model},
      {"prompt_version", r.prompt_version},
      {"endpoint", r.endpoint},
      {"attempts", r.attempts},
      {"latency_ms", r.latency_ms},
      {"prompt_tokens", r.prompt_tokens},
      {"completion_tokens", r.completion_tokens},
      {"created_unix_ms", r.created_unix_ms},
      {"completed_unix_ms", r.completed_unix_ms},
  };
}

StatusOr<AuditRecord> AuditRecordFromJson(const json& j) {
  AuditRecord rec;
  Reader r(j, "");
  const json* crop = r.Find("crop");
  if (r.ok() && crop == nullptr) r.Fail("crop", "missing");
  if (!r.ok()) return r.status();
  StatusOr<CropRecord> c = CropRecordFromJson(*crop);
  if (!c.ok()) return c.status().WithContext("crop");
  rec.crop = std::move(c).value();
  std::string key = rec.crop.audit_key;
  r.Str("audit_key", &key);
  if (r.ok() && key != rec.crop.audit_key) r.Fail("audit_key", "differs from crop.audit_key");
  const json* audit = r.Find("audit");
  if (audit != nullptr) {
    StatusOr<CanonicalAudit> a = CanonicalAuditFromJson(*audit);
    if (!a.ok()) return a.status();
    rec.audit = std::move(a).value();
  }
  std::string status;
  r.Str("status", &status);
  if (r.ok()) {
    auto s = AuditStatusFromName(status);
    if (!s)
      r.Fail("status", "unknown status '" + status + "'");
    else
      rec.status = *s;
  }
  if (const json* v = r.Find("repairs"); v != nullptr) {
    if (!v->is_array()) {
      r.Fail("repairs", "expected a list of strings");
    } else {
      for (const json& e : *v) {
        if (!e.is_string()) {
          r.Fail("repairs", "expected a list of strings");
          break;
        }
        rec.repairs.push_back(e.get<std::string>());
      }
    }
  }
  r.Str("error", &rec.error);
  r.Str("raw_response", &rec.raw_response);
  r.Str("finish_reason", &rec.finish_reason);
  r.Str("model", &rec.model);
  r.Str("prompt_version", &rec.prompt_version);
  r.Str("endpoint", &rec.endpoint);
  r.Int("attempts", &rec.attempts);
  r.Double("latency_ms", &rec.latency_ms);
  r.Int("prompt_tokens", &rec.prompt_tokens);
  r.Int("completion_tokens", &rec.completion_tokens);
  r.Int64("created_unix_ms", &rec.created_unix_ms);
  r.Int64("completed_unix_ms", &rec.completed_unix_ms);
  if (!r.ok()) return r.status();
  return rec;
}

std::string AuditRecordToJsonLine(const AuditRecord& r) { return Dump(AuditRecordToJson(r)); }

StatusOr<AuditRecord> AuditRecordFromJsonLine(std::string_view line) {
  json j = json::parse(line, nullptr, /*allow_exceptions=*/false);
  if (j.is_discarded()) return Status::InvalidArgument("not a JSON object");
  return AuditRecordFromJson(j);
}

std::string CropRecordToJsonLine(const CropRecord& c) { return Dump(CropRecordToJson(c)); }

StatusOr<CropRecord> CropRecordFromJsonLine(std::string_view line) {
  json j = json::parse(line, nullptr, /*allow_exceptions=*/false);
  if (j.is_discarded()) return Status::InvalidArgument("not a JSON object");
  return CropRecordFromJson(j);
}

}  // namespace visa

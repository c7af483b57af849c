#include "storage/row_codec.h"

#include <cmath>
#include <sstream>
#include <vector>

#include "storage/packed.h"

namespace visa::storage::internal {
namespace {

std::vector<std::string> Split(const std::string& columns) {
  std::vector<std::string> out;
  std::stringstream ss(columns);
  std::string c;
  while (std::getline(ss, c, ',')) {
    size_t b = c.find_first_not_of(' ');
    out.push_back(c.substr(b));
  }
  return out;
}

}  // namespace

const std::string& CropColumns() {
  static const std::string k = "scene_token, sample_token, annotation_class, image_hash, crop";
  return k;
}

const std::string& AuditColumns() {
  static const std::string k =
      "status, cls, confidence, confusion_mask, visibility, reliability, completed_ms, audit";
  return k;
}

const std::string& SelectRecordSql() {
  static const std::string k = "SELECT audit_key, attempts, error, created_ms, " + CropColumns() +
                               ", " + AuditColumns() + " FROM items";
  return k;
}

std::string Placeholders(int first, int count) {
  std::string s;
  for (int i = 0; i < count; ++i) s += (i ? ", ?" : "?") + std::to_string(first + i);
  return s;
}

std::string ExcludedAssignments(const std::string& columns) {
  std::string s;
  for (const std::string& c : Split(columns)) s += (s.empty() ? "" : ", ") + c + " = excluded." + c;
  return s;
}

std::string NullAssignments(const std::string& columns) {
  std::string s;
  for (const std::string& c : Split(columns)) s += (s.empty() ? "" : ", ") + c + " = NULL";
  return s;
}

std::string ParamAssignments(const std::string& columns, int first) {
  std::string s;
  int i = first;
  for (const std::string& c : Split(columns)) {
    s += (s.empty() ? "" : ", ") + c + " = ?" + std::to_string(i++);
  }
  return s;
}

namespace {

// Packed crop blob, format 1: byte 1; flags (bit 0: instance_token equals audit_key, bit 1:
// occluded); [instance_token]; annotation_token; scene_name; frame_index; box_index; camera;
// category_name; tight box x0 y0 x1 y1; padded box; depth; visibility_ratio; lidar_points;
// visibility_token; source width, height; crop width, height; image_path.
constexpr uint8_t kCropFormat = 1;
// Packed audit blob, format 1: byte 1; presence bits (0 confusions, 1 subtype, 2 attributes,
// 3 motion_likelihood, 4 reason); [n, n x (class byte, confidence)]; [subtype]; [attribute
// bits]; [motion]; [reason]; n repairs + strings; raw_response; finish_reason; model;
// prompt_version; endpoint; latency_ms; prompt_tokens; completion_tokens.
constexpr uint8_t kAuditFormat = 1;

void PackCrop(const CropRecord& c, std::string* out) {
  PackWriter w(out);
  w.Byte(kCropFormat);
  bool same = c.instance_token == c.audit_key;
  w.Byte(static_cast<uint8_t>((same ? 1 : 0) | (c.occluded ? 2 : 0)));
  if (!same) w.Str(c.instance_token);
  w.Str(c.annotation_token);
  w.Str(c.scene_name);
  w.Int(c.frame_index);
  w.Int(c.box_index);
  w.Str(c.camera);
  w.Str(c.category_name);
  for (const Box2D* b : {&c.tight_box, &c.padded_box}) {
    w.Double(b->x0);
    w.Double(b->y0);
    w.Double(b->x1);
    w.Double(b->y1);
  }
  w.Double(c.depth);
  w.Double(c.visibility_ratio);
  w.Int(c.lidar_points);
  w.Str(c.visibility_token);
  w.Int(c.source_width);
  w.Int(c.source_height);
  w.Int(c.crop_width);
  w.Int(c.crop_height);
  w.Str(c.image_path);
}

bool UnpackCrop(std::string_view blob, CropRecord* c) {
  PackReader r(blob);
  uint8_t format = 0, flags = 0;
  if (!r.Byte(&format) || format != kCropFormat || !r.Byte(&flags)) return false;
  if (flags & 1) {
    c->instance_token = c->audit_key;
  } else if (!r.Str(&c->instance_token)) {
    return false;
  }
  c->occluded = (flags & 2) != 0;
  bool ok = r.Str(&c->annotation_token) && r.Str(&c->scene_name) && r.Int(&c->frame_index) &&
            r.Int(&c->box_index) && r.Str(&c->camera) && r.Str(&c->category_name);
  for (Box2D* b : {&c->tight_box, &c->padded_box}) {
    ok = ok && r.Double(&b->x0) && r.Double(&b->y0) && r.Double(&b->x1) && r.Double(&b->y1);
  }
  return ok && r.Double(&c->depth) && r.Double(&c->visibility_ratio) && r.Int(&c->lidar_points) &&
         r.Str(&c->visibility_token) && r.Int(&c->source_width) && r.Int(&c->source_height) &&
         r.Int(&c->crop_width) && r.Int(&c->crop_height) && r.Str(&c->image_path) && r.AtEnd();
}

void PackAudit(const AuditRecord& rec, std::string* out) {
  const CanonicalAudit& a = rec.audit;
  PackWriter w(out);
  w.Byte(kAuditFormat);
  w.Byte(static_cast<uint8_t>((a.confusions ? 1 : 0) | (a.subtype ? 2 : 0) |
                              (a.attributes ? 4 : 0) | (a.motion_likelihood ? 8 : 0) |
                              (a.reason ? 16 : 0)));
  if (a.confusions) {
    w.UInt(a.confusions->size());
    for (const Confusion& c : *a.confusions) {
      w.Byte(static_cast<uint8_t>(Index(c.cls)));
      w.Double(c.confidence);
    }
  }
  if (a.subtype) w.Str(*a.subtype);
  if (a.attributes) {
    uint64_t bits = 0;
    for (int i = 0; i < kNumAttributes; ++i) bits |= uint64_t{(*a.attributes)[i]} << i;
    w.UInt(bits);
  }
  if (a.motion_likelihood) w.Double(*a.motion_likelihood);
  if (a.reason) w.Str(*a.reason);
  w.UInt(rec.repairs.size());
  for (const std::string& s : rec.repairs) w.Str(s);
  w.Str(rec.raw_response);
  w.Str(rec.finish_reason);
  w.Str(rec.model);
  w.Str(rec.prompt_version);
  w.Str(rec.endpoint);
  w.Double(rec.latency_ms);
  w.Int(rec.prompt_tokens);
  w.Int(rec.completion_tokens);
}

bool UnpackAudit(std::string_view blob, AuditRecord* rec) {
  CanonicalAudit& a = rec->audit;
  PackReader r(blob);
  uint8_t format = 0, present = 0;
  if (!r.Byte(&format) || format != kAuditFormat || !r.Byte(&present)) return false;
  if (present & 1) {
    uint64_t n = 0;
    if (!r.UInt(&n) || n > 64) return false;
    std::vector<Confusion> list(n);
    for (Confusion& c : list) {
      uint8_t cls = 0;
      if (!r.Byte(&cls) || cls >= kNumObjectClasses || !r.Double(&c.confidence)) return false;
      c.cls = ObjectClassAt(cls);
    }
    a.confusions = std::move(list);
  }
  if (present & 2) {
    a.subtype.emplace();
    if (!r.Str(&*a.subtype)) return false;
  }
  if (present & 4) {
    uint64_t bits = 0;
    if (!r.UInt(&bits)) return false;
    std::array<bool, kNumAttributes> u{};
    for (int i = 0; i < kNumAttributes; ++i) u[i] = (bits >> i) & 1;
    a.attributes = u;
  }
  if (present & 8) {
    a.motion_likelihood.emplace();
    if (!r.Double(&*a.motion_likelihood)) return false;
  }
  if (present & 16) {
    a.reason.emplace();
    if (!r.Str(&*a.reason)) return false;
  }
  uint64_t n = 0;
  if (!r.UInt(&n) || n > (1u << 20)) return false;
  rec->repairs.resize(n);
  for (std::string& s : rec->repairs) {
    if (!r.Str(&s)) return false;
  }
  return r.Str(&rec->raw_response) && r.Str(&rec->finish_reason) && r.Str(&rec->model) &&
         r.Str(&rec->prompt_version) && r.Str(&rec->endpoint) && r.Double(&rec->latency_ms) &&
         r.Int(&rec->prompt_tokens) && r.Int(&rec->completion_tokens) && r.AtEnd();
}

}  // namespace

void BindCrop(Stmt& s, int p, const CropRecord& c, std::string* packed) {
  s.BindTextRef(p, c.scene_token);
  s.BindTextRef(p + 1, c.sample_token);
  if (c.annotation_class)
    s.BindInt(p + 2, Index(*c.annotation_class));
  else
    s.BindNull(p + 2);
  s.BindTextRef(p + 3, c.image_hash);
  PackCrop(c, packed);
  s.BindBlobRef(p + 4, *packed);
}

void BindAudit(Stmt& s, int p, const AuditRecord& r, std::string* packed) {
  const CanonicalAudit& a = r.audit;
  s.BindInt(p, static_cast<int>(r.status));
  if (a.cls)
    s.BindInt(p + 1, Index(*a.cls));
  else
    s.BindNull(p + 1);
  s.BindOptDouble(p + 2, a.confidence);
  if (a.confusions) {
    int64_t mask = 0;
    for (const Confusion& c : *a.confusions) mask |= int64_t{1} << Index(c.cls);
    s.BindInt(p + 3, mask);
  } else {
    s.BindNull(p + 3);
  }
  if (a.visibility)
    s.BindInt(p + 4, static_cast<int>(*a.visibility));
  else
    s.BindNull(p + 4);
  s.BindOptDouble(p + 5, a.reliability);
  s.BindInt(p + 6, r.completed_unix_ms);
  PackAudit(r, packed);
  s.BindBlobRef(p + 7, *packed);
}

StatusOr<CropRecord> ReadCrop(const Stmt& s, int p, const std::string& audit_key) {
  CropRecord c;
  c.audit_key = audit_key;
  c.scene_token = s.Text(p);
  c.sample_token = s.Text(p + 1);
  if (!s.IsNull(p + 2)) {
    int64_t v = s.Int(p + 2);
    if (v < 0 || v >= kNumObjectClasses) {
      return Status::DataLoss("item '" + audit_key + "': bad annotation_class");
    }
    c.annotation_class = ObjectClassAt(static_cast<int>(v));
  }
  c.image_hash = s.Text(p + 3);
  if (!UnpackCrop(s.BlobView(p + 4), &c)) {
    return Status::DataLoss("item '" + audit_key + "': undecodable crop blob");
  }
  return c;
}

StatusOr<AuditRecord> ReadRecord(const Stmt& s) {
  AuditRecord r;
  std::string key = s.Text(0);
  auto bad = [&key](const std::string& what) {
    return Status::DataLoss("audit '" + key + "': undecodable " + what);
  };
  r.attempts = static_cast<int>(s.Int(1));
  r.error = s.Text(2);
  r.created_unix_ms = s.Int(3);
  StatusOr<CropRecord> crop = ReadCrop(s, 4, key);
  if (!crop.ok()) return crop.status();
  r.crop = std::move(crop).value();
  const int p = 4 + kCropParams;
  int64_t status = s.Int(p);
  if (s.IsNull(p) || status < 0 || status > 3) return bad("status");
  r.status = static_cast<AuditStatus>(status);
  CanonicalAudit& a = r.audit;
  if (!s.IsNull(p + 1)) {
    int64_t v = s.Int(p + 1);
    if (v < 0 || v >= kNumObjectClasses) return bad("class");
    a.cls = ObjectClassAt(static_cast<int>(v));
  }
  a.confidence = s.OptDouble(p + 2);
  if (!s.IsNull(p + 4)) {
    int64_t v = s.Int(p + 4);
    if (v < 0 || v > 2) return bad("visibility");
    a.visibility = static_cast<Visibility>(v);
  }
  a.reliability = s.OptDouble(p + 5);
  r.completed_unix_ms = s.Int(p + 6);
  if (!UnpackAudit(s.BlobView(p + 7), &r)) return bad("audit blob");
  return r;
}

// The checks below run for every record a bank writes: the field names of their messages are
// built only when a check fails.
Status ValidateCrop(const CropRecord& c, const std::string& where) {
  auto bad = [&where](const char* field, const char* what) {
    return Status::InvalidArgument((where.empty() ? "crop" : where + ".crop") + "." + field + ": " +
                                   what);
  };
  if (c.audit_key.empty()) return bad("audit_key", "empty");
  if (c.annotation_class && Index(*c.annotation_class) >= kNumObjectClasses) {
    return bad("annotation_class", "out of range");
  }
  for (auto [v, name] : {std::pair{c.tight_box.x0, "tight_box"},
                         {c.tight_box.y0, "tight_box"},
                         {c.tight_box.x1, "tight_box"},
                         {c.tight_box.y1, "tight_box"},
                         {c.padded_box.x0, "padded_box"},
                         {c.padded_box.y0, "padded_box"},
                         {c.padded_box.x1, "padded_box"},
                         {c.padded_box.y1, "padded_box"},
                         {c.depth, "depth"},
                         {c.visibility_ratio, "visibility_ratio"}}) {
    if (!std::isfinite(v)) return bad(name, "not a finite number");
  }
  return Status::Ok();
}

Status ValidateForStorage(const AuditRecord& r, const std::string& where) {
  VISA_RETURN_IF_ERROR(ValidateCrop(r.crop, where));
  auto bad = [&where](const std::string& field, const char* what) {
    return Status::InvalidArgument((where.empty() ? "" : where + ".") + field + ": " + what);
  };
  auto finite = [](const std::optional<double>& v) { return !v || std::isfinite(*v); };
  if (static_cast<int>(r.status) > 3) return bad("status", "out of range");
  const CanonicalAudit& x = r.audit;
  if (x.cls && Index(*x.cls) >= kNumObjectClasses) {
    return bad("audit.nuScenes_class", "out of range");
  }
  if (x.visibility && static_cast<int>(*x.visibility) > 2) {
    return bad("audit.visibility", "out of range");
  }
  if (!finite(x.confidence)) return bad("audit.class_confidence", "not a finite number");
  if (!finite(x.motion_likelihood)) return bad("audit.motion_likelihood", "not a finite number");
  if (!finite(x.reliability)) return bad("audit.visual_reliability", "not a finite number");
  if (x.confusions) {
    for (size_t i = 0; i < x.confusions->size(); ++i) {
      const Confusion& c = (*x.confusions)[i];
      auto field = [i](const char* f) {
        return "audit.possible_confusions[" + std::to_string(i) + "]." + f;
      };
      if (Index(c.cls) >= kNumObjectClasses) return bad(field("class"), "out of range");
      if (!std::isfinite(c.confidence)) return bad(field("confidence"), "not a finite number");
    }
  }
  if (!std::isfinite(r.latency_ms)) return bad("latency_ms", "not a finite number");
  return Status::Ok();
}

}  // namespace visa::storage::internal

#include "storage/row_codec.h"

#include <array>
#include <cmath>
#include <optional>
#include <sstream>
#include <string_view>
#include <tuple>
#include <vector>

#include "core/audit_ranges.h"
#include "core/record_limits.h"
#include "core/view_key.h"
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
  static const std::string k =
      "scene_token, sample_token, annotation_class, image_hash, crop, instance_key, view_rank, "
      "priority";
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

// The two directions of a blob: Packer writes a field, Unpacker reads it back into the same
// place (false when the blob is truncated or corrupt). CropBlob and AuditBlob below name each
// blob's fields once, in order, for both: a field cannot be written without being read.
class Packer {
 public:
  static constexpr bool kReads = false;
  explicit Packer(std::string* out) : w_(out) {}
  bool Byte(uint8_t b) {
    w_.Byte(b);
    return true;
  }
  bool Field(const std::string& v) {
    w_.Str(v);
    return true;
  }
  bool Field(int v) {
    w_.Int(v);
    return true;
  }
  bool Field(double v) {
    w_.Double(v);
    return true;
  }
  bool Field(const Box2D& b) {
    for (double v : {b.x0, b.y0, b.x1, b.y1}) w_.Double(v);
    return true;
  }
  bool Field(const std::vector<Confusion>& list) {
    w_.UInt(list.size());
    for (const Confusion& c : list) {
      w_.Byte(static_cast<uint8_t>(Index(c.cls)));
      w_.Double(c.confidence);
    }
    return true;
  }
  bool Field(const std::array<bool, kNumAttributes>& u) {
    uint64_t bits = 0;
    for (int i = 0; i < kNumAttributes; ++i) bits |= uint64_t{u[i]} << i;
    w_.UInt(bits);
    return true;
  }
  bool Field(const std::vector<std::string>& list) {
    w_.UInt(list.size());
    for (const std::string& s : list) w_.Str(s);
    return true;
  }
  // An optional field whose presence bit is set when it has a value.
  template <typename T>
  bool Optional(const std::optional<T>& v) {
    return !v || Field(*v);
  }
  bool End() const { return true; }

 private:
  PackWriter w_;
};

class Unpacker {
 public:
  static constexpr bool kReads = true;
  explicit Unpacker(std::string_view blob) : r_(blob) {}
  bool Byte(uint8_t& b) { return r_.Byte(&b); }
  bool Field(std::string& v) { return r_.Str(&v); }
  bool Field(int& v) { return r_.Int(&v); }
  bool Field(double& v) { return r_.Double(&v); }
  bool Field(Box2D& b) {
    return r_.Double(&b.x0) && r_.Double(&b.y0) && r_.Double(&b.x1) && r_.Double(&b.y1);
  }
  bool Field(std::vector<Confusion>& list) {
    uint64_t n = 0;
    if (!r_.UInt(&n) || n > kMaxConfusions) return false;
    list.assign(n, Confusion{});
    for (Confusion& c : list) {
      uint8_t cls = 0;
      if (!r_.Byte(&cls) || cls >= kNumObjectClasses || !r_.Double(&c.confidence)) return false;
      c.cls = ObjectClassAt(cls);
    }
    return true;
  }
  bool Field(std::array<bool, kNumAttributes>& u) {
    uint64_t bits = 0;
    if (!r_.UInt(&bits)) return false;
    for (int i = 0; i < kNumAttributes; ++i) u[i] = (bits >> i) & 1;
    return true;
  }
  bool Field(std::vector<std::string>& list) {
    uint64_t n = 0;
    if (!r_.UInt(&n) || n > (1u << 20)) return false;
    list.resize(n);
    for (std::string& s : list) {
      if (!r_.Str(&s)) return false;
    }
    return true;
  }
  // Called only for a field whose presence bit is set: the field gets a value.
  template <typename T>
  bool Optional(std::optional<T>& v) {
    return Field(v.emplace());
  }
  bool End() const { return r_.AtEnd(); }

 private:
  PackReader r_;
};

// Packed crop blob, format 1: byte 1; flags (bit 0: instance_token equals audit_key, bit 1:
// occluded); [instance_token]; annotation_token; scene_name; frame_index; box_index; camera;
// category_name; tight box x0 y0 x1 y1; padded box; depth; visibility_ratio; lidar_points;
// visibility_token; source width, height; crop width, height; image_path.
// Reading needs c.audit_key set.
constexpr uint8_t kCropFormat = 1;

template <typename Io, typename Crop>
bool CropBlob(Io& io, Crop& c) {
  uint8_t format = kCropFormat;
  if (!io.Byte(format) || format != kCropFormat) return false;
  const bool same_key = c.instance_token == c.audit_key;
  uint8_t flags = static_cast<uint8_t>((same_key ? 1 : 0) | (c.occluded ? 2 : 0));
  if (!io.Byte(flags)) return false;
  if constexpr (Io::kReads) {
    c.occluded = (flags & 2) != 0;
    if (flags & 1) c.instance_token = c.audit_key;
  }
  if (!(flags & 1) && !io.Field(c.instance_token)) return false;
  return io.Field(c.annotation_token) && io.Field(c.scene_name) && io.Field(c.frame_index) &&
         io.Field(c.box_index) && io.Field(c.camera) && io.Field(c.category_name) &&
         io.Field(c.tight_box) && io.Field(c.padded_box) && io.Field(c.depth) &&
         io.Field(c.visibility_ratio) && io.Field(c.lidar_points) && io.Field(c.visibility_token) &&
         io.Field(c.source_width) && io.Field(c.source_height) && io.Field(c.crop_width) &&
         io.Field(c.crop_height) && io.Field(c.image_path) && io.End();
}

// Packed audit blob, format 1: byte 1; presence bits (0 confusions, 1 subtype, 2 attributes,
// 3 motion_likelihood, 4 reason); [n, n x (class byte, confidence)]; [subtype]; [attribute
// bits]; [motion]; [reason]; n repairs + strings; raw_response; finish_reason; model;
// prompt_version; endpoint; latency_ms; prompt_tokens; completion_tokens.
constexpr uint8_t kAuditFormat = 1;

template <typename Io, typename Record>
bool AuditBlob(Io& io, Record& rec) {
  auto& a = rec.audit;
  uint8_t format = kAuditFormat;
  if (!io.Byte(format) || format != kAuditFormat) return false;
  // The optional fields in presence-bit order, which is also their order in the blob.
  auto optionals = std::tie(a.confusions, a.subtype, a.attributes, a.motion_likelihood, a.reason);
  uint8_t present = 0;
  std::apply(
      [&present](const auto&... o) {
        int bit = 0;
        ((present |= static_cast<uint8_t>((o.has_value() ? 1 : 0) << bit++)), ...);
      },
      optionals);
  if (!io.Byte(present)) return false;
  const bool ok = std::apply(
      [&io, present](auto&... o) {
        int bit = 0;
        return ((((present >> bit++) & 1) == 0 || io.Optional(o)) && ...);
      },
      optionals);
  return ok && io.Field(rec.repairs) && io.Field(rec.raw_response) && io.Field(rec.finish_reason) &&
         io.Field(rec.model) && io.Field(rec.prompt_version) && io.Field(rec.endpoint) &&
         io.Field(rec.latency_ms) && io.Field(rec.prompt_tokens) &&
         io.Field(rec.completion_tokens) && io.End();
}

void PackCrop(const CropRecord& c, std::string* out) {
  Packer p(out);
  CropBlob(p, c);
}

bool UnpackCrop(std::string_view blob, CropRecord* c) {
  Unpacker u(blob);
  return CropBlob(u, *c);
}

void PackAudit(const AuditRecord& rec, std::string* out) {
  Packer p(out);
  AuditBlob(p, rec);
}

bool UnpackAudit(std::string_view blob, AuditRecord* rec) {
  Unpacker u(blob);
  return AuditBlob(u, *rec);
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
  if (c.instance_key.empty())
    s.BindNull(p + 5);
  else
    s.BindTextRef(p + 5, c.instance_key);
  s.BindInt(p + 6, c.view_rank);
  s.BindInt(p + 7, c.priority);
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
  if (!s.IsNull(p + 5)) c.instance_key = s.Text(p + 5);
  c.view_rank = static_cast<int>(s.Int(p + 6));
  c.priority = static_cast<int>(s.Int(p + 7));
  if (Status v = CheckViewFields(c); !v.ok()) {
    return Status::DataLoss("item '" + audit_key + "': " + v.message());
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
  VISA_RETURN_IF_ERROR(CheckCropLimits(c, where.empty() ? "crop" : where + ".crop"));
  if (Status v = CheckViewFields(c, where.empty() ? "crop." : where + ".crop."); !v.ok()) return v;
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
  VISA_RETURN_IF_ERROR(CheckRecordLimits(r, where));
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
  return CheckAuditRanges(x, where.empty() ? "audit" : where + ".audit");
}

}  // namespace visa::storage::internal

#include "storage/row_codec.h"

#include <bit>
#include <cmath>
#include <nlohmann/json.hpp>
#include <sstream>
#include <vector>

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

std::string EncodeConfusions(const std::vector<Confusion>& list) {
  std::string out;
  out.reserve(list.size() * 9);
  for (const Confusion& c : list) {
    out.push_back(static_cast<char>(Index(c.cls)));
    uint64_t bits = std::bit_cast<uint64_t>(c.confidence);
    for (int i = 0; i < 8; ++i) out.push_back(static_cast<char>((bits >> (8 * i)) & 0xff));
  }
  return out;
}

bool DecodeConfusions(const std::string& blob, std::vector<Confusion>* out) {
  if (blob.size() % 9 != 0) return false;
  for (size_t p = 0; p < blob.size(); p += 9) {
    int cls = static_cast<unsigned char>(blob[p]);
    if (cls >= kNumObjectClasses) return false;
    uint64_t bits = 0;
    for (int i = 0; i < 8; ++i) {
      bits |= uint64_t{static_cast<unsigned char>(blob[p + 1 + i])} << (8 * i);
    }
    out->push_back({ObjectClassAt(cls), std::bit_cast<double>(bits)});
  }
  return true;
}

Status Finite(double v, const std::string& field) {
  if (std::isfinite(v)) return Status::Ok();
  return Status::InvalidArgument(field + ": not a finite number");
}

Status Finite(const std::optional<double>& v, const std::string& field) {
  return v ? Finite(*v, field) : Status::Ok();
}

}  // namespace

const std::string& CropColumns() {
  static const std::string k =
      "instance_token, annotation_token, scene_token, scene_name, sample_token, frame_index, "
      "box_index, camera, category_name, annotation_class, tight_x0, tight_y0, tight_x1, "
      "tight_y1, padded_x0, padded_y0, padded_x1, padded_y1, depth, visibility_ratio, occluded, "
      "lidar_points, visibility_token, source_width, source_height, crop_width, crop_height, "
      "image_path, image_hash";
  return k;
}

const std::string& AuditColumns() {
  static const std::string k =
      "status, cls, confidence, confusions, confusion_mask, subtype, attributes, motion, "
      "visibility, reliability, reason, repairs, raw_response, finish_reason, model, "
      "prompt_version, endpoint, latency_ms, prompt_tokens, completion_tokens, completed_ms";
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

void BindCrop(Stmt& s, int p, const CropRecord& c) {
  if (c.instance_token == c.audit_key)
    s.BindNull(p);
  else
    s.BindText(p, c.instance_token);
  s.BindText(p + 1, c.annotation_token);
  s.BindText(p + 2, c.scene_token);
  s.BindText(p + 3, c.scene_name);
  s.BindText(p + 4, c.sample_token);
  s.BindInt(p + 5, c.frame_index);
  s.BindInt(p + 6, c.box_index);
  s.BindText(p + 7, c.camera);
  s.BindText(p + 8, c.category_name);
  if (c.annotation_class)
    s.BindInt(p + 9, Index(*c.annotation_class));
  else
    s.BindNull(p + 9);
  const Box2D* boxes[2] = {&c.tight_box, &c.padded_box};
  for (int b = 0; b < 2; ++b) {
    s.BindDouble(p + 10 + 4 * b, boxes[b]->x0);
    s.BindDouble(p + 11 + 4 * b, boxes[b]->y0);
    s.BindDouble(p + 12 + 4 * b, boxes[b]->x1);
    s.BindDouble(p + 13 + 4 * b, boxes[b]->y1);
  }
  s.BindDouble(p + 18, c.depth);
  s.BindDouble(p + 19, c.visibility_ratio);
  s.BindInt(p + 20, c.occluded ? 1 : 0);
  s.BindInt(p + 21, c.lidar_points);
  s.BindText(p + 22, c.visibility_token);
  s.BindInt(p + 23, c.source_width);
  s.BindInt(p + 24, c.source_height);
  s.BindInt(p + 25, c.crop_width);
  s.BindInt(p + 26, c.crop_height);
  s.BindText(p + 27, c.image_path);
  s.BindText(p + 28, c.image_hash);
}

void BindAudit(Stmt& s, int p, const AuditRecord& r) {
  const CanonicalAudit& a = r.audit;
  s.BindInt(p, static_cast<int>(r.status));
  if (a.cls)
    s.BindInt(p + 1, Index(*a.cls));
  else
    s.BindNull(p + 1);
  s.BindOptDouble(p + 2, a.confidence);
  if (a.confusions) {
    s.BindBlob(p + 3, EncodeConfusions(*a.confusions));
    int64_t mask = 0;
    for (const Confusion& c : *a.confusions) mask |= int64_t{1} << Index(c.cls);
    s.BindInt(p + 4, mask);
  } else {
    s.BindNull(p + 3);
    s.BindNull(p + 4);
  }
  s.BindOptText(p + 5, a.subtype);
  if (a.attributes) {
    int64_t bits = 0;
    for (int i = 0; i < kNumAttributes; ++i) bits |= int64_t{(*a.attributes)[i]} << i;
    s.BindInt(p + 6, bits);
  } else {
    s.BindNull(p + 6);
  }
  s.BindOptDouble(p + 7, a.motion_likelihood);
  if (a.visibility)
    s.BindInt(p + 8, static_cast<int>(*a.visibility));
  else
    s.BindNull(p + 8);
  s.BindOptDouble(p + 9, a.reliability);
  s.BindOptText(p + 10, a.reason);
  if (r.repairs.empty())
    s.BindNull(p + 11);
  else
    s.BindText(p + 11, nlohmann::json(r.repairs).dump(-1, ' ', false,
                                                      nlohmann::json::error_handler_t::replace));
  s.BindText(p + 12, r.raw_response);
  s.BindText(p + 13, r.finish_reason);
  s.BindText(p + 14, r.model);
  s.BindText(p + 15, r.prompt_version);
  s.BindText(p + 16, r.endpoint);
  s.BindDouble(p + 17, r.latency_ms);
  s.BindInt(p + 18, r.prompt_tokens);
  s.BindInt(p + 19, r.completion_tokens);
  s.BindInt(p + 20, r.completed_unix_ms);
}

StatusOr<CropRecord> ReadCrop(const Stmt& s, int p, const std::string& audit_key) {
  CropRecord c;
  c.audit_key = audit_key;
  c.instance_token = s.IsNull(p) ? audit_key : s.Text(p);
  c.annotation_token = s.Text(p + 1);
  c.scene_token = s.Text(p + 2);
  c.scene_name = s.Text(p + 3);
  c.sample_token = s.Text(p + 4);
  c.frame_index = static_cast<int>(s.Int(p + 5));
  c.box_index = static_cast<int>(s.Int(p + 6));
  c.camera = s.Text(p + 7);
  c.category_name = s.Text(p + 8);
  if (!s.IsNull(p + 9)) {
    int64_t v = s.Int(p + 9);
    if (v < 0 || v >= kNumObjectClasses) {
      return Status::DataLoss("item '" + audit_key + "': bad annotation_class " +
                              std::to_string(v));
    }
    c.annotation_class = ObjectClassAt(static_cast<int>(v));
  }
  c.tight_box = {s.Double(p + 10), s.Double(p + 11), s.Double(p + 12), s.Double(p + 13)};
  c.padded_box = {s.Double(p + 14), s.Double(p + 15), s.Double(p + 16), s.Double(p + 17)};
  c.depth = s.Double(p + 18);
  c.visibility_ratio = s.Double(p + 19);
  c.occluded = s.Int(p + 20) != 0;
  c.lidar_points = static_cast<int>(s.Int(p + 21));
  c.visibility_token = s.Text(p + 22);
  c.source_width = static_cast<int>(s.Int(p + 23));
  c.source_height = static_cast<int>(s.Int(p + 24));
  c.crop_width = static_cast<int>(s.Int(p + 25));
  c.crop_height = static_cast<int>(s.Int(p + 26));
  c.image_path = s.Text(p + 27);
  c.image_hash = s.Text(p + 28);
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
  if (!s.IsNull(p + 3)) {
    std::vector<Confusion> list;
    if (!DecodeConfusions(s.Blob(p + 3), &list)) return bad("confusions");
    a.confusions = std::move(list);
  }
  a.subtype = s.OptText(p + 5);
  if (!s.IsNull(p + 6)) {
    int64_t bits = s.Int(p + 6);
    std::array<bool, kNumAttributes> u{};
    for (int i = 0; i < kNumAttributes; ++i) u[i] = (bits >> i) & 1;
    a.attributes = u;
  }
  a.motion_likelihood = s.OptDouble(p + 7);
  if (!s.IsNull(p + 8)) {
    int64_t v = s.Int(p + 8);
    if (v < 0 || v > 2) return bad("visibility");
    a.visibility = static_cast<Visibility>(v);
  }
  a.reliability = s.OptDouble(p + 9);
  a.reason = s.OptText(p + 10);
  if (!s.IsNull(p + 11)) {
    nlohmann::json j = nlohmann::json::parse(s.Text(p + 11), nullptr, false);
    if (!j.is_array()) return bad("repairs");
    for (const auto& e : j) {
      if (!e.is_string()) return bad("repairs");
      r.repairs.push_back(e.get<std::string>());
    }
  }
  r.raw_response = s.Text(p + 12);
  r.finish_reason = s.Text(p + 13);
  r.model = s.Text(p + 14);
  r.prompt_version = s.Text(p + 15);
  r.endpoint = s.Text(p + 16);
  r.latency_ms = s.Double(p + 17);
  r.prompt_tokens = static_cast<int>(s.Int(p + 18));
  r.completion_tokens = static_cast<int>(s.Int(p + 19));
  r.completed_unix_ms = s.Int(p + 20);
  return r;
}

Status ValidateCrop(const CropRecord& c, const std::string& where) {
  const std::string f = where.empty() ? "crop" : where + ".crop";
  if (c.audit_key.empty()) return Status::InvalidArgument(f + ".audit_key: empty");
  if (c.annotation_class && Index(*c.annotation_class) >= kNumObjectClasses) {
    return Status::InvalidArgument(f + ".annotation_class: out of range");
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
    VISA_RETURN_IF_ERROR(Finite(v, f + "." + name));
  }
  return Status::Ok();
}

Status ValidateForStorage(const AuditRecord& r, const std::string& where) {
  VISA_RETURN_IF_ERROR(ValidateCrop(r.crop, where));
  const std::string a = where.empty() ? "audit" : where + ".audit";
  if (static_cast<int>(r.status) > 3) {
    return Status::InvalidArgument((where.empty() ? "" : where + ".") + "status: out of range");
  }
  const CanonicalAudit& x = r.audit;
  if (x.cls && Index(*x.cls) >= kNumObjectClasses) {
    return Status::InvalidArgument(a + ".nuScenes_class: out of range");
  }
  if (x.visibility && static_cast<int>(*x.visibility) > 2) {
    return Status::InvalidArgument(a + ".visibility: out of range");
  }
  VISA_RETURN_IF_ERROR(Finite(x.confidence, a + ".class_confidence"));
  VISA_RETURN_IF_ERROR(Finite(x.motion_likelihood, a + ".motion_likelihood"));
  VISA_RETURN_IF_ERROR(Finite(x.reliability, a + ".visual_reliability"));
  if (x.confusions) {
    for (size_t i = 0; i < x.confusions->size(); ++i) {
      const Confusion& c = (*x.confusions)[i];
      std::string f = a + ".possible_confusions[" + std::to_string(i) + "]";
      if (Index(c.cls) >= kNumObjectClasses) {
        return Status::InvalidArgument(f + ".class: out of range");
      }
      VISA_RETURN_IF_ERROR(Finite(c.confidence, f + ".confidence"));
    }
  }
  VISA_RETURN_IF_ERROR(
      Finite(r.latency_ms, (where.empty() ? std::string() : where + ".") + "latency_ms"));
  return Status::Ok();
}

}  // namespace visa::storage::internal

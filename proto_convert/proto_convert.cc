#include "proto_convert/proto_convert.h"

#include <string>

#include "core/view_key.h"

namespace visa::proto_convert {
namespace {

void BoxToProto(const Box2D& b, v1::Box2D* out) {
  out->set_x0(b.x0);
  out->set_y0(b.y0);
  out->set_x1(b.x1);
  out->set_y1(b.y1);
}

Box2D BoxFromProto(const v1::Box2D& b) { return Box2D{b.x0(), b.y0(), b.x1(), b.y1()}; }

// The fields of v1::Attributes in the order of core/taxonomy.h's Attribute.
struct AttributeField {
  const char* name;
  bool (v1::Attributes::*has)() const;
  bool (v1::Attributes::*get)() const;
  void (v1::Attributes::*set)(bool);
};
constexpr AttributeField kAttributeFields[kNumAttributes] = {
    {"vehicle_like", &v1::Attributes::has_vehicle_like, &v1::Attributes::vehicle_like,
     &v1::Attributes::set_vehicle_like},
    {"large_vehicle", &v1::Attributes::has_large_vehicle, &v1::Attributes::large_vehicle,
     &v1::Attributes::set_large_vehicle},
    {"long_body", &v1::Attributes::has_long_body, &v1::Attributes::long_body,
     &v1::Attributes::set_long_body},
    {"box_shaped_object", &v1::Attributes::has_box_shaped_object,
     &v1::Attributes::box_shaped_object, &v1::Attributes::set_box_shaped_object},
    {"two_wheeler", &v1::Attributes::has_two_wheeler, &v1::Attributes::two_wheeler,
     &v1::Attributes::set_two_wheeler},
    {"vulnerable_road_user", &v1::Attributes::has_vulnerable_road_user,
     &v1::Attributes::vulnerable_road_user, &v1::Attributes::set_vulnerable_road_user},
    {"traffic_control_object", &v1::Attributes::has_traffic_control_object,
     &v1::Attributes::traffic_control_object, &v1::Attributes::set_traffic_control_object},
    {"construction_like_object", &v1::Attributes::has_construction_like_object,
     &v1::Attributes::construction_like_object, &v1::Attributes::set_construction_like_object},
    {"static_obstacle", &v1::Attributes::has_static_obstacle, &v1::Attributes::static_obstacle,
     &v1::Attributes::set_static_obstacle},
    {"thin_vertical_object", &v1::Attributes::has_thin_vertical_object,
     &v1::Attributes::thin_vertical_object, &v1::Attributes::set_thin_vertical_object},
};

Status BadEnum(const std::string& field, int value) {
  return Status::InvalidArgument(field + ": unknown value " + std::to_string(value));
}

}  // namespace

v1::ObjectClass ToProto(ObjectClass c) { return static_cast<v1::ObjectClass>(Index(c) + 1); }

std::optional<ObjectClass> FromProto(v1::ObjectClass c) {
  int v = static_cast<int>(c);
  if (v < 1 || v > kNumObjectClasses) return std::nullopt;
  return ObjectClassAt(v - 1);
}

v1::Visibility ToProto(Visibility v) {
  return static_cast<v1::Visibility>(static_cast<int>(v) + 1);
}

std::optional<Visibility> FromProto(v1::Visibility v) {
  int i = static_cast<int>(v);
  if (i < 1 || i > 3) return std::nullopt;
  return static_cast<Visibility>(i - 1);
}

v1::AuditStatus ToProto(AuditStatus s) {
  return static_cast<v1::AuditStatus>(static_cast<int>(s) + 1);
}

std::optional<AuditStatus> FromProto(v1::AuditStatus s) {
  int i = static_cast<int>(s);
  if (i < 1 || i > 4) return std::nullopt;
  return static_cast<AuditStatus>(i - 1);
}

namespace {

// The strings of `in` moved (kMove, `in` is a record the caller gives up) or copied.
template <bool kMove, typename S>
decltype(auto) Take(S& s) {
  if constexpr (kMove) {
    return std::move(s);
  } else {
    return static_cast<const S&>(s);
  }
}

template <bool kMove, typename Crop>
void CropToProto(Crop& in, v1::CropRecord* out) {
  out->set_audit_key(Take<kMove>(in.audit_key));
  out->set_instance_token(Take<kMove>(in.instance_token));
  out->set_annotation_token(Take<kMove>(in.annotation_token));
  out->set_scene_token(Take<kMove>(in.scene_token));
  out->set_scene_name(Take<kMove>(in.scene_name));
  out->set_sample_token(Take<kMove>(in.sample_token));
  out->set_frame_index(in.frame_index);
  out->set_box_index(in.box_index);
  out->set_camera(Take<kMove>(in.camera));
  out->set_category_name(Take<kMove>(in.category_name));
  if (in.annotation_class) {
    out->set_annotation_class(ToProto(*in.annotation_class));
  } else {
    out->clear_annotation_class();
  }
  BoxToProto(in.tight_box, out->mutable_tight_box());
  BoxToProto(in.padded_box, out->mutable_padded_box());
  out->set_depth(in.depth);
  out->set_visibility_ratio(in.visibility_ratio);
  out->set_occluded(in.occluded);
  out->set_lidar_points(in.lidar_points);
  out->set_visibility_token(Take<kMove>(in.visibility_token));
  out->set_source_width(in.source_width);
  out->set_source_height(in.source_height);
  out->set_crop_width(in.crop_width);
  out->set_crop_height(in.crop_height);
  out->set_image_path(Take<kMove>(in.image_path));
  out->set_image_hash(Take<kMove>(in.image_hash));
  out->set_view_rank(in.view_rank);
  out->set_instance_key(Take<kMove>(in.instance_key));
  out->set_priority(in.priority);
}

}  // namespace

void ToProto(const CropRecord& in, v1::CropRecord* out) { CropToProto<false>(in, out); }

StatusOr<CropRecord> FromProto(const v1::CropRecord& in) {
  CropRecord c;
  c.audit_key = in.audit_key();
  c.instance_token = in.instance_token();
  c.annotation_token = in.annotation_token();
  c.scene_token = in.scene_token();
  c.scene_name = in.scene_name();
  c.sample_token = in.sample_token();
  c.frame_index = in.frame_index();
  c.box_index = in.box_index();
  c.camera = in.camera();
  c.category_name = in.category_name();
  if (in.has_annotation_class()) {
    c.annotation_class = FromProto(in.annotation_class());
    if (!c.annotation_class) return BadEnum("annotation_class", in.annotation_class());
  }
  c.tight_box = BoxFromProto(in.tight_box());
  c.padded_box = BoxFromProto(in.padded_box());
  c.depth = in.depth();
  c.visibility_ratio = in.visibility_ratio();
  c.occluded = in.occluded();
  c.lidar_points = in.lidar_points();
  c.visibility_token = in.visibility_token();
  c.source_width = in.source_width();
  c.source_height = in.source_height();
  c.crop_width = in.crop_width();
  c.crop_height = in.crop_height();
  c.image_path = in.image_path();
  c.image_hash = in.image_hash();
  c.view_rank = in.view_rank();
  c.instance_key = in.instance_key();
  c.priority = in.priority();
  VISA_RETURN_IF_ERROR(CheckViewFields(c));
  return c;
}

void ToProto(const CanonicalAudit& in, v1::CanonicalAudit* out) {
  out->Clear();
  if (in.cls) out->set_object_class(ToProto(*in.cls));
  if (in.confidence) out->set_confidence(*in.confidence);
  if (in.confusions) {
    v1::ConfusionList* list = out->mutable_confusions();
    for (const Confusion& c : *in.confusions) {
      v1::Confusion* pc = list->add_confusions();
      pc->set_object_class(ToProto(c.cls));
      pc->set_confidence(c.confidence);
    }
  }
  if (in.subtype) out->set_subtype(*in.subtype);
  if (in.attributes) {
    v1::Attributes* v = out->mutable_attributes();
    for (int i = 0; i < kNumAttributes; ++i) (v->*kAttributeFields[i].set)((*in.attributes)[i]);
  }
  if (in.motion_likelihood) out->set_motion_likelihood(*in.motion_likelihood);
  if (in.visibility) out->set_visibility(ToProto(*in.visibility));
  if (in.reliability) out->set_reliability(*in.reliability);
  if (in.reason) out->set_reason(*in.reason);
}

StatusOr<CanonicalAudit> FromProto(const v1::CanonicalAudit& in) {
  CanonicalAudit a;
  if (in.has_object_class()) {
    a.cls = FromProto(in.object_class());
    if (!a.cls) return BadEnum("audit.object_class", in.object_class());
  }
  if (in.has_confidence()) a.confidence = in.confidence();
  if (in.has_confusions()) {
    const auto& list = in.confusions().confusions();
    if (list.size() > 3) {
      return Status::InvalidArgument("audit.confusions: " + std::to_string(list.size()) +
                                     " given, at most 3");
    }
    std::vector<Confusion> out;
    for (int i = 0; i < list.size(); ++i) {
      std::optional<ObjectClass> cls = FromProto(list[i].object_class());
      if (!cls) {
        return BadEnum("audit.confusions[" + std::to_string(i) + "].object_class",
                       list[i].object_class());
      }
      out.push_back(Confusion{*cls, list[i].confidence()});
    }
    a.confusions = std::move(out);
  }
  if (in.has_subtype()) a.subtype = in.subtype();
  if (in.has_attributes()) {
    const v1::Attributes& v = in.attributes();
    std::array<bool, kNumAttributes> u{};
    for (int i = 0; i < kNumAttributes; ++i) {
      const AttributeField& f = kAttributeFields[i];
      if (!(v.*f.has)()) {
        return Status::InvalidArgument(std::string("audit.attributes.") + f.name +
                                       ": absent; give all " + std::to_string(kNumAttributes) +
                                       " attributes, or leave audit.attributes unset");
      }
      u[i] = (v.*f.get)();
    }
    a.attributes = u;
  }
  if (in.has_motion_likelihood()) a.motion_likelihood = in.motion_likelihood();
  if (in.has_visibility()) {
    a.visibility = FromProto(in.visibility());
    if (!a.visibility) return BadEnum("audit.visibility", in.visibility());
  }
  if (in.has_reliability()) a.reliability = in.reliability();
  if (in.has_reason()) a.reason = in.reason();
  return a;
}

namespace {

template <bool kMove, typename Record>
void RecordToProto(Record& in, v1::AuditRecord* out) {
  CropToProto<kMove>(in.crop, out->mutable_crop());
  ToProto(in.audit, out->mutable_audit());
  out->set_status(ToProto(in.status));
  out->clear_repairs();
  for (auto& r : in.repairs) out->add_repairs(Take<kMove>(r));
  out->set_error(Take<kMove>(in.error));
  out->set_raw_response(Take<kMove>(in.raw_response));
  out->set_finish_reason(Take<kMove>(in.finish_reason));
  out->set_model(Take<kMove>(in.model));
  out->set_prompt_version(Take<kMove>(in.prompt_version));
  out->set_endpoint(Take<kMove>(in.endpoint));
  out->set_attempts(in.attempts);
  out->set_latency_ms(in.latency_ms);
  out->set_prompt_tokens(in.prompt_tokens);
  out->set_completion_tokens(in.completion_tokens);
  out->set_created_unix_ms(in.created_unix_ms);
  out->set_completed_unix_ms(in.completed_unix_ms);
}

}  // namespace

void ToProto(const AuditRecord& in, v1::AuditRecord* out) { RecordToProto<false>(in, out); }
void ToProto(AuditRecord&& in, v1::AuditRecord* out) { RecordToProto<true>(in, out); }

StatusOr<AuditRecord> FromProto(const v1::AuditRecord& in) {
  AuditRecord r;
  StatusOr<CropRecord> crop = FromProto(in.crop());
  if (!crop.ok()) return crop.status().WithContext("crop");
  r.crop = std::move(*crop);
  StatusOr<CanonicalAudit> audit = FromProto(in.audit());
  if (!audit.ok()) return audit.status();
  r.audit = std::move(*audit);
  std::optional<AuditStatus> status = FromProto(in.status());
  if (!status) return BadEnum("status", in.status());
  r.status = *status;
  r.repairs.assign(in.repairs().begin(), in.repairs().end());
  r.error = in.error();
  r.raw_response = in.raw_response();
  r.finish_reason = in.finish_reason();
  r.model = in.model();
  r.prompt_version = in.prompt_version();
  r.endpoint = in.endpoint();
  r.attempts = in.attempts();
  r.latency_ms = in.latency_ms();
  r.prompt_tokens = in.prompt_tokens();
  r.completion_tokens = in.completion_tokens();
  r.created_unix_ms = in.created_unix_ms();
  r.completed_unix_ms = in.completed_unix_ms();
  return r;
}

}  // namespace visa::proto_convert

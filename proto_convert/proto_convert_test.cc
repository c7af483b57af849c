#include "proto_convert/proto_convert.h"

#include <gtest/gtest.h>

namespace visa::proto_convert {
namespace {

AuditRecord FullRecord() {
  AuditRecord r;
  CropRecord& c = r.crop;
  c.audit_key = "e93e98b63d3b40209056d129dc53ceee";
  c.instance_token = "e93e98b63d3b40209056d129dc53ceee";
  c.annotation_token = "ann1";
  c.scene_token = "scene1";
  c.scene_name = "scene-0061";
  c.sample_token = "sample7";
  c.frame_index = 7;
  c.box_index = 3;
  c.camera = "CAM_FRONT_LEFT";
  c.category_name = "vehicle.bus.rigid";
  c.annotation_class = ObjectClass::kBus;
  c.tight_box = {10.5, 20.25, 110, 220};
  c.padded_box = {0, 0, 130, 240};
  c.depth = 17.5;
  c.visibility_ratio = 0.42;
  c.occluded = false;
  c.lidar_points = 311;
  c.visibility_token = "3";
  c.source_width = 1600;
  c.source_height = 900;
  c.crop_width = 130;
  c.crop_height = 240;
  c.image_path = "crops/e93e.jpg";
  c.image_hash = "0123456789abcdef";
  CanonicalAudit& a = r.audit;
  a.cls = ObjectClass::kTruck;
  a.confidence = 0.71;
  a.confusions = std::vector<Confusion>{{ObjectClass::kBus, 0.2}, {ObjectClass::kTrailer, 0.05}};
  a.subtype = "box truck";
  a.attributes = std::array<bool, kNumAttributes>{true,  true,  true,  true,  false,
                                                  false, false, false, false, true};
  a.motion_likelihood = 0.6;
  a.visibility = Visibility::kPartial;
  a.reliability = 0.55;
  a.reason = "Large boxy vehicle, partly hidden.";
  r.status = AuditStatus::kRepaired;
  r.repairs = {"class 'Truck' -> truck", "class_confidence 71 read as a percentage"};
  r.error = "";
  r.raw_response = "```json\n{\"nuScenes_class\": \"Truck\"}\n```";
  r.finish_reason = "stop";
  r.model = "Qwen/Qwen3-VL-8B-Instruct";
  r.prompt_version = "p1-abcdef";
  r.endpoint = "http://127.0.0.1:8000/v1";
  r.attempts = 2;
  r.latency_ms = 812.5;
  r.prompt_tokens = 1200;
  r.completion_tokens = 180;
  r.created_unix_ms = 1765000000000;
  r.completed_unix_ms = 1765000001234;
  return r;
}

StatusOr<AuditRecord> ThroughTheWire(const AuditRecord& r) {
  v1::AuditRecord pb;
  ToProto(r, &pb);
  std::string wire;
  EXPECT_TRUE(pb.SerializeToString(&wire));
  v1::AuditRecord back;
  EXPECT_TRUE(back.ParseFromString(wire));
  return FromProto(back);
}

TEST(ProtoConvertTest, FullRecordRoundTripsThroughTheWire) {
  AuditRecord r = FullRecord();
  StatusOr<AuditRecord> back = ThroughTheWire(r);
  ASSERT_TRUE(back.ok()) << back.status().ToString();
  EXPECT_EQ(*back, r);
}

TEST(ProtoConvertTest, ViewAndPriorityFieldsRoundTrip) {
  AuditRecord r = FullRecord();
  r.crop.audit_key += "#v3";
  r.crop.view_rank = 3;
  r.crop.instance_key = "e93e98b63d3b40209056d129dc53ceee";
  r.crop.priority = 1;
  StatusOr<AuditRecord> back = ThroughTheWire(r);
  ASSERT_TRUE(back.ok()) << back.status().ToString();
  EXPECT_EQ(*back, r);

  v1::CropRecord pb;
  ToProto(r.crop, &pb);
  pb.set_view_rank(2);  // the key says view 3
  StatusOr<CropRecord> bad = FromProto(pb);
  ASSERT_FALSE(bad.ok());
  EXPECT_EQ(bad.status().code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(bad.status().message().rfind("audit_key:", 0), 0u) << bad.status().message();
}

TEST(ProtoConvertTest, UnknownFieldsStayUnknownNotDefault) {
  AuditRecord r = FullRecord();
  r.crop.annotation_class.reset();
  r.audit = CanonicalAudit{};  // every field invalid
  r.status = AuditStatus::kInvalid;
  r.error = "no JSON object in the answer";
  v1::AuditRecord pb;
  ToProto(r, &pb);
  EXPECT_FALSE(pb.crop().has_annotation_class());
  EXPECT_FALSE(pb.audit().has_object_class());
  EXPECT_FALSE(pb.audit().has_confidence());
  EXPECT_FALSE(pb.audit().has_attributes());
  EXPECT_FALSE(pb.audit().has_reliability());
  StatusOr<AuditRecord> back = ThroughTheWire(r);
  ASSERT_TRUE(back.ok()) << back.status().ToString();
  EXPECT_EQ(*back, r);
}

TEST(ProtoConvertTest, ZeroAndFalseAreKeptAsValidValues) {
  AuditRecord r = FullRecord();
  r.audit.confidence = 0.0;
  r.audit.attributes = std::array<bool, kNumAttributes>{};
  r.audit.confusions = std::vector<Confusion>{};
  r.audit.subtype = "";
  v1::AuditRecord pb;
  ToProto(r, &pb);
  EXPECT_TRUE(pb.audit().has_confidence());
  EXPECT_TRUE(pb.audit().has_confusions());
  EXPECT_TRUE(pb.audit().has_subtype());
  StatusOr<AuditRecord> back = ThroughTheWire(r);
  ASSERT_TRUE(back.ok());
  EXPECT_EQ(*back, r);
}

TEST(ProtoConvertTest, EveryEnumValueMapsBothWays) {
  for (int i = 0; i < kNumObjectClasses; ++i) {
    ObjectClass c = ObjectClassAt(i);
    EXPECT_EQ(static_cast<int>(ToProto(c)), OccupancyLabel(c));
    EXPECT_EQ(FromProto(ToProto(c)), c);
  }
  for (Visibility v : {Visibility::kClear, Visibility::kPartial, Visibility::kPoor}) {
    EXPECT_EQ(FromProto(ToProto(v)), v);
  }
  for (AuditStatus s :
       {AuditStatus::kValid, AuditStatus::kRepaired, AuditStatus::kInvalid, AuditStatus::kFailed}) {
    EXPECT_EQ(FromProto(ToProto(s)), s);
  }
  EXPECT_EQ(FromProto(v1::OBJECT_CLASS_UNSPECIFIED), std::nullopt);
  EXPECT_EQ(FromProto(v1::AUDIT_STATUS_UNSPECIFIED), std::nullopt);
}

TEST(ProtoConvertTest, BadWireValuesAreInvalidArgumentNamingTheField) {
  struct Case {
    const char* name;
    void (*mutate)(v1::AuditRecord*);
    const char* field;
  };
  const Case cases[] = {
      {"annotation class out of range",
       [](v1::AuditRecord* p) {
         p->mutable_crop()->set_annotation_class(static_cast<v1::ObjectClass>(42));
       },
       "crop: annotation_class"},
      {"audited class unspecified",
       [](v1::AuditRecord* p) {
         p->mutable_audit()->set_object_class(v1::OBJECT_CLASS_UNSPECIFIED);
       },
       "audit.object_class"},
      {"nine attributes",
       [](v1::AuditRecord* p) {
         p->mutable_audit()->mutable_attributes()->clear_thin_vertical_object();
       },
       "audit.attributes"},
      {"four confusions",
       [](v1::AuditRecord* p) {
         auto* l = p->mutable_audit()->mutable_confusions();
         l->add_confusions()->set_object_class(v1::OBJECT_CLASS_CAR);
         l->add_confusions()->set_object_class(v1::OBJECT_CLASS_BARRIER);
       },
       "audit.confusions"},
      {"confusion class unspecified",
       [](v1::AuditRecord* p) {
         p->mutable_audit()->mutable_confusions()->mutable_confusions(0)->set_object_class(
             v1::OBJECT_CLASS_UNSPECIFIED);
       },
       "audit.confusions[0].object_class"},
      {"visibility out of range",
       [](v1::AuditRecord* p) {
         p->mutable_audit()->set_visibility(static_cast<v1::Visibility>(9));
       },
       "audit.visibility"},
      {"status unspecified",
       [](v1::AuditRecord* p) { p->set_status(v1::AUDIT_STATUS_UNSPECIFIED); }, "status"},
  };
  for (const Case& c : cases) {
    v1::AuditRecord pb;
    ToProto(FullRecord(), &pb);
    c.mutate(&pb);
    StatusOr<AuditRecord> r = FromProto(pb);
    ASSERT_FALSE(r.ok()) << c.name;
    EXPECT_EQ(r.status().code(), StatusCode::kInvalidArgument) << c.name;
    EXPECT_EQ(r.status().message().rfind(c.field, 0), 0u) << c.name << ": " << r.status().message();
  }
}

// Each attribute travels in the field of its name: the one set in the core record (by its
// taxonomy index) is the one set on the wire, for every one of the ten.
TEST(ProtoConvertTest, EachAttributeTravelsInTheFieldOfItsName) {
  const google::protobuf::Descriptor* d = v1::Attributes::descriptor();
  ASSERT_EQ(d->field_count(), kNumAttributes);
  for (int i = 0; i < kNumAttributes; ++i) {
    AuditRecord r = FullRecord();
    std::array<bool, kNumAttributes> only{};
    only[i] = true;
    r.audit.attributes = only;
    v1::AuditRecord pb;
    ToProto(r, &pb);
    const v1::Attributes& a = pb.audit().attributes();
    for (int j = 0; j < kNumAttributes; ++j) {
      const google::protobuf::FieldDescriptor* f = d->field(j);
      EXPECT_TRUE(a.GetReflection()->HasField(a, f)) << f->name();
      EXPECT_EQ(a.GetReflection()->GetBool(a, f), i == j) << i << " " << f->name();
    }
    EXPECT_EQ(d->field(i)->name(), AttributeKey(static_cast<Attribute>(i)));
    StatusOr<AuditRecord> back = FromProto(pb);
    ASSERT_TRUE(back.ok()) << back.status().message();
    EXPECT_EQ(back->audit.attributes, only);
  }
}

}  // namespace
}  // namespace visa::proto_convert

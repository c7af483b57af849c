#include "core/record_json.h"

#include <gtest/gtest.h>

namespace visa {
namespace {

AuditRecord SampleRecord() {
  AuditRecord r;
  r.crop.audit_key = "0a1b2c";
  r.crop.instance_token = "0a1b2c";
  r.crop.scene_token = "scene-1";
  r.crop.frame_index = 3;
  r.crop.box_index = 7;
  r.crop.camera = "CAM_BACK_LEFT";
  r.crop.category_name = "vehicle.bus.rigid";
  r.crop.annotation_class = ObjectClass::kBus;
  r.crop.tight_box = {10.5, 20, 110, 220.25};
  r.crop.padded_box = {0, 0, 130, 240};
  r.crop.depth = 12.5;
  r.crop.visibility_ratio = 0.8;
  r.crop.lidar_points = 41;
  r.crop.source_width = 1600;
  r.crop.source_height = 900;
  r.crop.image_hash = Hex64(0x1234);
  r.audit.cls = ObjectClass::kBus;
  r.audit.confidence = 0.9;
  r.audit.confusions = std::vector<Confusion>{{ObjectClass::kTruck, 0.3}};
  r.audit.attributes = std::array<bool, kNumAttributes>{true, true, true, true};
  r.audit.visibility = Visibility::kPartial;
  r.audit.reliability = 0.7;
  r.audit.reason = "long box body with windows";
  r.status = AuditStatus::kRepaired;
  r.repairs = {"class 'Bus' -> bus"};
  r.raw_response = "```json\n{\"nuScenes_class\": \"Bus\"}\n```";
  r.attempts = 2;
  r.created_unix_ms = 1700000000000;
  return r;
}

TEST(RecordJsonTest, AuditRecordRoundTripsLosslessly) {
  AuditRecord in = SampleRecord();
  std::string line = AuditRecordToJsonLine(in);
  EXPECT_EQ(line.find('\n'), std::string::npos);
  StatusOr<AuditRecord> out = AuditRecordFromJsonLine(line);
  ASSERT_TRUE(out.ok()) << out.status().ToString();
  EXPECT_EQ(*out, in);
  EXPECT_EQ(AuditRecordToJsonLine(*out), line);
}

TEST(RecordJsonTest, UnknownFieldsStayUnknown) {
  AuditRecord in = SampleRecord();
  in.audit = CanonicalAudit{};
  nlohmann::json j = CanonicalAuditToJson(in.audit);
  EXPECT_TRUE(j["nuScenes_class"].is_null());
  EXPECT_TRUE(j["attributes"].is_null());
  StatusOr<AuditRecord> out = AuditRecordFromJsonLine(AuditRecordToJsonLine(in));
  ASSERT_TRUE(out.ok());
  EXPECT_FALSE(out->audit.attributes.has_value());
  EXPECT_FALSE(out->audit.confidence.has_value());
}

TEST(RecordJsonTest, ErrorsNameTheField) {
  nlohmann::json j = AuditRecordToJson(SampleRecord());
  j["crop"]["tight_box"] = {1, 2};
  EXPECT_EQ(AuditRecordFromJson(j).status().message(),
            "crop: tight_box: expected [x0, y0, x1, y1]");
  j = AuditRecordToJson(SampleRecord());
  j["audit"]["nuScenes_class"] = "spaceship";
  EXPECT_EQ(AuditRecordFromJson(j).status().message(),
            "audit.nuScenes_class: unknown object class 'spaceship'");
  j = AuditRecordToJson(SampleRecord());
  j["status"] = "great";
  EXPECT_EQ(AuditRecordFromJson(j).status().code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(AuditRecordFromJsonLine("{not json").status().message(), "not a JSON object");
  EXPECT_EQ(CropRecordFromJsonLine("{}").status().message(), "audit_key: missing or empty");
}

// Integers from a line a user hands over (an export, a manifest) must fit the field: an int field
// given 2^32 + 3 would have wrapped to 3, an int64 one given 2^64 - 1 to -1.
TEST(RecordJsonTest, IntegersOutsideTheirFieldsRangeAreRefusedNamingTheField) {
  nlohmann::json j = AuditRecordToJson(SampleRecord());
  j["crop"]["box_index"] = (int64_t{1} << 32) + 3;
  Status st = AuditRecordFromJson(j).status();
  EXPECT_EQ(st.code(), StatusCode::kInvalidArgument);
  EXPECT_NE(st.message().find("box_index"), std::string::npos) << st.ToString();
  EXPECT_NE(st.message().find("4294967299 is outside"), std::string::npos) << st.ToString();

  j = AuditRecordToJson(SampleRecord());
  j["created_unix_ms"] = nlohmann::json::parse("18446744073709551615");
  st = AuditRecordFromJson(j).status();
  EXPECT_EQ(st.code(), StatusCode::kInvalidArgument);
  EXPECT_NE(st.message().find("created_unix_ms"), std::string::npos) << st.ToString();

  j = AuditRecordToJson(SampleRecord());
  j["crop"]["source_width"] = -(int64_t{1} << 40);
  EXPECT_EQ(AuditRecordFromJson(j).status().code(), StatusCode::kInvalidArgument);

  j = AuditRecordToJson(SampleRecord());
  j["created_unix_ms"] = nlohmann::json::parse("9223372036854775807");
  StatusOr<AuditRecord> max = AuditRecordFromJson(j);
  ASSERT_TRUE(max.ok()) << max.status().ToString();
  EXPECT_EQ(max->created_unix_ms, INT64_MAX);
}

TEST(RecordJsonTest, CropRecordRoundTrips) {
  CropRecord c = SampleRecord().crop;
  StatusOr<CropRecord> out = CropRecordFromJsonLine(CropRecordToJsonLine(c));
  ASSERT_TRUE(out.ok());
  EXPECT_EQ(*out, c);
}

TEST(RecordJsonTest, ViewAndPriorityFieldsRoundTripAndAreWrittenOnlyWhenSet) {
  CropRecord first = SampleRecord().crop;
  nlohmann::json j = CropRecordToJson(first);
  EXPECT_FALSE(j.contains("view_rank"));
  EXPECT_FALSE(j.contains("instance_key"));
  EXPECT_FALSE(j.contains("priority"));

  CropRecord view = first;
  view.audit_key = "0a1b2c#v2";
  view.view_rank = 2;
  view.instance_key = "0a1b2c";
  view.priority = 1;
  j = CropRecordToJson(view);
  EXPECT_EQ(j["view_rank"], 2);
  EXPECT_EQ(j["instance_key"], "0a1b2c");
  EXPECT_EQ(j["priority"], 1);
  StatusOr<CropRecord> out = CropRecordFromJsonLine(CropRecordToJsonLine(view));
  ASSERT_TRUE(out.ok()) << out.status().ToString();
  EXPECT_EQ(*out, view);

  AuditRecord rec = SampleRecord();
  rec.crop = view;
  StatusOr<AuditRecord> back = AuditRecordFromJsonLine(AuditRecordToJsonLine(rec));
  ASSERT_TRUE(back.ok()) << back.status().ToString();
  EXPECT_EQ(*back, rec);
}

TEST(RecordJsonTest, InconsistentViewFieldsAreRefusedNamingTheField) {
  nlohmann::json j = CropRecordToJson(SampleRecord().crop);
  j["view_rank"] = 1;  // a further view without its instance
  EXPECT_EQ(CropRecordFromJson(j).status().code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(CropRecordFromJson(j).status().message().rfind("instance_key:", 0), 0u);
  j["instance_key"] = "0a1b2c";  // but the key is not ViewKey(instance, 1)
  EXPECT_EQ(CropRecordFromJson(j).status().message().rfind("audit_key:", 0), 0u);
  j["audit_key"] = "0a1b2c#v1";
  EXPECT_TRUE(CropRecordFromJson(j).ok());
  j["view_rank"] = "1";
  EXPECT_EQ(CropRecordFromJson(j).status().message(), "view_rank: expected an integer");
}

}  // namespace
}  // namespace visa

// The training view is an allow-list: exactly the named fields survive, with their values;
// everything else (including fields added to the messages later) is left out.
#include "proto_convert/audit_view.h"

#include <gtest/gtest.h>

#include <set>
#include <string>
#include <vector>

#include "proto_convert/proto_convert.h"
#include "storage/sample_records.h"

namespace visa::proto_convert {
namespace {

namespace pb = google::protobuf;

// "crop.audit_key", "audit.confidence", ... for every field set in `m` (the top level's message
// fields recursed into once; repeated fields and deeper messages named whole).
void SetFields(const pb::Message& m, const std::string& prefix, std::set<std::string>* out) {
  std::vector<const pb::FieldDescriptor*> fields;
  m.GetReflection()->ListFields(m, &fields);
  for (const pb::FieldDescriptor* f : fields) {
    const std::string name = prefix + f->name();
    if (prefix.empty() && f->cpp_type() == pb::FieldDescriptor::CPPTYPE_MESSAGE &&
        !f->is_repeated()) {
      SetFields(m.GetReflection()->GetMessage(m, f), name + ".", out);
    } else {
      out->insert(name);
    }
  }
}

v1::AuditRecord Sample(int i) {
  v1::AuditRecord pb;
  ToProto(storage::SampleAudit(/*seed=*/3, i), &pb);
  return pb;
}

TEST(AuditViewTest, TrainingKeepsTheAllowListAndNothingElse) {
  const std::set<std::string> allowed = {"crop.audit_key",          "crop.instance_token",
                                         "crop.scene_token",        "crop.sample_token",
                                         "crop.frame_index",        "crop.box_index",
                                         "crop.annotation_class",   "audit.object_class",
                                         "audit.confidence",        "audit.confusions",
                                         "audit.subtype",           "audit.attributes",
                                         "audit.motion_likelihood", "audit.visibility",
                                         "audit.reliability",       "status"};
  for (int i = 0; i < 40; ++i) {
    const v1::AuditRecord full = Sample(i);
    const v1::AuditRecord slim = InView(full, v1::AUDIT_VIEW_TRAINING);
    std::set<std::string> got;
    SetFields(slim, "", &got);
    for (const std::string& f : got) EXPECT_TRUE(allowed.count(f)) << f << " leaked into the view";
    // What is kept is kept whole.
    EXPECT_EQ(slim.crop().audit_key(), full.crop().audit_key());
    EXPECT_EQ(slim.crop().instance_token(), full.crop().instance_token());
    EXPECT_EQ(slim.crop().scene_token(), full.crop().scene_token());
    EXPECT_EQ(slim.crop().sample_token(), full.crop().sample_token());
    EXPECT_EQ(slim.crop().frame_index(), full.crop().frame_index());
    EXPECT_EQ(slim.crop().box_index(), full.crop().box_index());
    EXPECT_EQ(slim.crop().has_annotation_class(), full.crop().has_annotation_class());
    EXPECT_EQ(slim.crop().annotation_class(), full.crop().annotation_class());
    EXPECT_EQ(slim.status(), full.status());
    v1::CanonicalAudit want = full.audit();
    want.clear_reason();
    EXPECT_EQ(slim.audit().SerializeAsString(), want.SerializeAsString());
    EXPECT_TRUE(slim.raw_response().empty());
    EXPECT_TRUE(slim.crop().image_path().empty());
    EXPECT_FALSE(slim.audit().has_reason());
    // The full view is the record unchanged.
    EXPECT_EQ(InView(full, v1::AUDIT_VIEW_FULL).SerializeAsString(), full.SerializeAsString());
  }
}

TEST(AuditViewTest, TrainingIsAboutASixthOfTheBytes) {
  size_t full = 0, slim = 0;
  for (int i = 0; i < 100; ++i) {
    const v1::AuditRecord r = Sample(i);
    full += r.ByteSizeLong();
    slim += InView(r, v1::AUDIT_VIEW_TRAINING).ByteSizeLong();
  }
  EXPECT_LT(slim * 4, full) << slim << " vs " << full;
}

TEST(AuditViewTest, UnknownViewsAreInvalidArgumentNamingTheField) {
  EXPECT_TRUE(CheckView(v1::AUDIT_VIEW_UNSPECIFIED, "view").ok());
  EXPECT_TRUE(CheckView(v1::AUDIT_VIEW_FULL, "view").ok());
  EXPECT_TRUE(CheckView(v1::AUDIT_VIEW_TRAINING, "view").ok());
  for (int bad : {3, 7, -1}) {
    Status s = CheckView(bad, "view");
    EXPECT_EQ(s.code(), StatusCode::kInvalidArgument);
    EXPECT_NE(s.message().find("view: unknown value " + std::to_string(bad)), std::string::npos)
        << s.message();
  }
}

}  // namespace
}  // namespace visa::proto_convert

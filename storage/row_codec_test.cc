// The row codec (row_codec.h) through a real bank file: a record with every field set to a
// value other than its default is written and read back, and compared field by field. A field
// that the codec writes but does not read back (or reads but does not write) fails here by
// name; the lists below name every field of CropRecord, CanonicalAudit and AuditRecord, and a
// structured binding keeps them complete (a new field does not compile until it is listed).
#include "storage/row_codec.h"

#include <gtest/gtest.h>

#include <filesystem>

#include "storage/bank.h"
#include "storage/sample_records.h"
#include "storage/test_bank.h"
#include "tests/tooling/subprocess.h"

namespace visa::storage {
namespace {

// Every field of each record, for the checks below.
// One field per line (clang-format would rewrap these lists differently on each run).
// clang-format off
#define VISA_CROP_FIELDS(X) \
  X(audit_key)              \
  X(instance_token)         \
  X(annotation_token)       \
  X(scene_token)            \
  X(scene_name)             \
  X(sample_token)           \
  X(frame_index)            \
  X(box_index)              \
  X(camera)                 \
  X(category_name)          \
  X(annotation_class)       \
  X(tight_box)              \
  X(padded_box)             \
  X(depth)                  \
  X(visibility_ratio)       \
  X(occluded)               \
  X(lidar_points)           \
  X(visibility_token)       \
  X(source_width)           \
  X(source_height)          \
  X(crop_width)             \
  X(crop_height)            \
  X(image_path)             \
  X(image_hash)             \
  X(view_rank)              \
  X(instance_key)           \
  X(priority)
#define VISA_AUDIT_FIELDS(X) \
  X(cls)                     \
  X(confidence)              \
  X(confusions)              \
  X(subtype)                 \
  X(attributes)              \
  X(motion_likelihood)       \
  X(visibility)              \
  X(reliability)             \
  X(reason)
#define VISA_RECORD_FIELDS(X) \
  X(status)                   \
  X(repairs)                  \
  X(error)                    \
  X(raw_response)             \
  X(finish_reason)            \
  X(model)                    \
  X(prompt_version)           \
  X(endpoint)                 \
  X(attempts)                 \
  X(latency_ms)               \
  X(prompt_tokens)            \
  X(completion_tokens)        \
  X(created_unix_ms)          \
  X(completed_unix_ms)
// clang-format on

// A realistic record (sample_records.h) with what SampleAudit may leave at its default set too;
// TheRecordOfTheTestSetsEveryField checks that nothing is left at its default.
AuditRecord EveryFieldSet() {
  AuditRecord r = SampleAudit(/*seed=*/9, /*i=*/2);
  r.crop.instance_token = "fedcba9876543210fedcba9876543210";  // not the key: in the blob
  r.crop.annotation_class = ObjectClass::kTruck;
  r.crop.occluded = true;
  r.crop.lidar_points = 42;
  r.crop.instance_key = r.crop.audit_key;  // a further view of that instance
  r.crop.audit_key += "#v3";
  r.crop.view_rank = 3;
  r.crop.priority = -2;
  CanonicalAudit& a = r.audit;
  a.cls = ObjectClass::kBus;
  a.confidence = 0.75;
  a.confusions = std::vector<Confusion>{{ObjectClass::kTruck, 0.125}, {ObjectClass::kCar, 0.0625}};
  a.subtype = "articulated";
  a.attributes = std::array<bool, kNumAttributes>{true, true, false, true};
  a.motion_likelihood = 0.5;
  a.visibility = Visibility::kPoor;
  a.reliability = 0.875;
  a.reason = "Long body, many windows.";
  r.status = AuditStatus::kRepaired;
  r.repairs = {"class 'Bus' -> bus", "class_confidence 75 read as a percentage"};
  r.error = "a note";
  r.attempts = 2;
  return r;
}

TEST(RowCodecTest, TheRecordOfTheTestSetsEveryField) {
  const AuditRecord r = EveryFieldSet();
  const AuditRecord d;
#define VISA_EXPECT_SET(f) EXPECT_NE(r.crop.f, d.crop.f) << "crop." #f " is left at its default";
  VISA_CROP_FIELDS(VISA_EXPECT_SET)
#undef VISA_EXPECT_SET
#define VISA_EXPECT_SET(f) EXPECT_NE(r.audit.f, d.audit.f) << "audit." #f " is left at its default";
  VISA_AUDIT_FIELDS(VISA_EXPECT_SET)
#undef VISA_EXPECT_SET
#define VISA_EXPECT_SET(f) EXPECT_NE(r.f, d.f) << #f " is left at its default";
  VISA_RECORD_FIELDS(VISA_EXPECT_SET)
#undef VISA_EXPECT_SET
}

// Compiles only while the records have exactly the fields the lists above name (a structured
// binding must name every member): a new field makes this test name it, and so check it.
TEST(RowCodecTest, TheListsNameEveryFieldOfTheRecords) {
  AuditRecord r = EveryFieldSet();
  auto& [audit_key, instance_token, annotation_token, scene_token, scene_name, sample_token,
         frame_index, box_index, camera, category_name, annotation_class, tight_box, padded_box,
         depth, visibility_ratio, occluded, lidar_points, visibility_token, source_width,
         source_height, crop_width, crop_height, image_path, image_hash, view_rank, instance_key,
         priority] = r.crop;
  auto& [cls, confidence, confusions, subtype, attributes, motion_likelihood, visibility,
         reliability, reason] = r.audit;
  auto& [crop, audit, status, repairs, error, raw_response, finish_reason, model, prompt_version,
         endpoint, attempts, latency_ms, prompt_tokens, completion_tokens, created_unix_ms,
         completed_unix_ms] = r;
  // The same names in the same order as the lists.
#define VISA_EXPECT_LISTED(f) EXPECT_EQ(static_cast<const void*>(&f), &r.crop.f) << #f;
  VISA_CROP_FIELDS(VISA_EXPECT_LISTED)
#undef VISA_EXPECT_LISTED
#define VISA_EXPECT_LISTED(f) EXPECT_EQ(static_cast<const void*>(&f), &r.audit.f) << #f;
  VISA_AUDIT_FIELDS(VISA_EXPECT_LISTED)
#undef VISA_EXPECT_LISTED
#define VISA_EXPECT_LISTED(f) EXPECT_EQ(static_cast<const void*>(&f), &r.f) << #f;
  VISA_RECORD_FIELDS(VISA_EXPECT_LISTED)
#undef VISA_EXPECT_LISTED
  EXPECT_EQ(&crop, &r.crop);
  EXPECT_EQ(&audit, &r.audit);
}

TEST(RowCodecTest, EveryFieldSurvivesTheBankFieldByField) {
  const std::string dir = visa::testing::MakeTempDir("row_codec");
  std::unique_ptr<Bank> bank = OpenTestBank(dir, 2);
  ASSERT_NE(bank, nullptr);
  AuditRecord same_key = EveryFieldSet();  // the other form of the crop blob
  same_key.crop.audit_key = "11112222333344445555666677778888";
  same_key.crop.instance_key.clear();
  same_key.crop.view_rank = 0;
  same_key.crop.instance_token = same_key.crop.audit_key;
  same_key.crop.occluded = false;
  for (const AuditRecord& want : {EveryFieldSet(), same_key}) {
    ASSERT_TRUE(bank->CommitAudits({want}).ok());
    StatusOr<AuditRecord> got = bank->GetAudit(want.key());
    ASSERT_TRUE(got.ok()) << got.status().ToString();
#define VISA_EXPECT_SAME(f) EXPECT_EQ(got->crop.f, want.crop.f) << "crop." #f;
    VISA_CROP_FIELDS(VISA_EXPECT_SAME)
#undef VISA_EXPECT_SAME
#define VISA_EXPECT_SAME(f) EXPECT_EQ(got->audit.f, want.audit.f) << "audit." #f;
    VISA_AUDIT_FIELDS(VISA_EXPECT_SAME)
#undef VISA_EXPECT_SAME
#define VISA_EXPECT_SAME(f) EXPECT_EQ(got->f, want.f) << #f;
    VISA_RECORD_FIELDS(VISA_EXPECT_SAME)
#undef VISA_EXPECT_SAME
    EXPECT_EQ(*got, want);
  }
  bank.reset();
  std::filesystem::remove_all(dir);
}

#undef VISA_CROP_FIELDS
#undef VISA_AUDIT_FIELDS
#undef VISA_RECORD_FIELDS

}  // namespace
}  // namespace visa::storage

// SubmitCrops' replace (visa.v1.SubmitCropsRequest.replace) against a real `visa serve`: a key
// stored with another image is rejected with advice a gRPC caller can follow; a writer may not
// replace (it would discard an audit); an admin's replace re-queues the key with the new image
// and drops the old audit; replace and plain crops mix in one stream.
#include <gtest/gtest.h>

#include <filesystem>
#include <string>
#include <vector>

#include "storage/bank.h"
#include "storage/sample_records.h"
#include "tests/service_harness.h"

namespace visa::testing {
namespace {

std::string ImageOf(const std::string& dir, const CropRecord& c) {
  return ReadFile(dir + "/" + c.image_path);
}

StatusOr<v1::SubmitCropsResponse> Submit(client::AuditClient* c,
                                         const std::vector<CropRecord>& crops,
                                         const std::vector<std::string>& images,
                                         const std::vector<bool>& replace) {
  auto s = c->StartSubmit(std::chrono::seconds(30));
  for (size_t i = 0; i < crops.size(); ++i) {
    EXPECT_TRUE(s->Write(crops[i], images[i], replace[i]));
  }
  return s->Finish();
}

TEST(SubmitReplaceTest, OnlyAnAdminReplacesAStoredImageAndTheAdviceSaysHow) {
  const std::string dir = MakeTempDir("submit_replace");
  std::vector<CropRecord> crops = WriteCropDataset(dir, 4);
  const AuditRecord audited = storage::SampleAudit(crops[0], 0);
  {
    storage::BankOptions o;
    o.create_shards = 1;
    auto bank = storage::Bank::Open(dir + "/bank", o);
    ASSERT_TRUE(bank.ok()) << bank.status().ToString();
    ASSERT_TRUE((*bank)->CommitAudits({audited}).ok());
  }
  ServerProcess server = ServerProcess::Start(dir);
  auto writer = server.Client(TestRole::kWriter);
  auto admin = server.Client(TestRole::kAdmin);

  // crops[0]'s key with crops[1]'s image: another image for an audited key.
  CropRecord other = crops[1];
  other.audit_key = other.instance_token = crops[0].audit_key;
  const std::string other_image = ImageOf(dir, crops[1]);

  StatusOr<v1::SubmitCropsResponse> plain = Submit(writer.get(), {other}, {other_image}, {false});
  ASSERT_TRUE(plain.ok()) << plain.status().ToString();
  EXPECT_EQ(plain->accepted(), 0);
  ASSERT_EQ(plain->rejections_size(), 1);
  const std::string& advice = plain->rejections(0).reason();
  EXPECT_NE(advice.find("already in the bank"), std::string::npos) << advice;
  EXPECT_NE(advice.find("submit it again with replace set, with an admin token"), std::string::npos)
      << advice;
  EXPECT_EQ(advice.find("enqueue with replace"), std::string::npos) << advice;

  StatusOr<v1::SubmitCropsResponse> by_writer =
      Submit(writer.get(), {other}, {other_image}, {true});
  ASSERT_TRUE(by_writer.ok()) << by_writer.status().ToString();
  EXPECT_EQ(by_writer->accepted(), 0);
  EXPECT_EQ(by_writer->replaced(), 0);
  ASSERT_EQ(by_writer->rejections_size(), 1);
  EXPECT_EQ(by_writer->rejections(0).reason().rfind("replace: needs the admin role", 0), 0u)
      << by_writer->rejections(0).reason();
  StatusOr<AuditRecord> still = writer->GetAudit(crops[0].audit_key);
  ASSERT_TRUE(still.ok()) << still.status().ToString();
  EXPECT_EQ(*still, audited);

  // One stream: a new key without replace, then the replacement, then a new key again (three
  // batches, each with its own replace flag).
  StatusOr<v1::SubmitCropsResponse> by_admin =
      Submit(admin.get(), {crops[2], other, crops[3]},
             {ImageOf(dir, crops[2]), other_image, ImageOf(dir, crops[3])}, {false, true, false});
  ASSERT_TRUE(by_admin.ok()) << by_admin.status().ToString();
  EXPECT_EQ(by_admin->rejected(), 0) << by_admin->DebugString();
  EXPECT_EQ(by_admin->accepted(), 3);
  EXPECT_EQ(by_admin->replaced(), 1);
  EXPECT_EQ(writer->GetAudit(crops[0].audit_key).status().code(), StatusCode::kNotFound);
  StatusOr<v1::Progress> p = writer->GetProgress();
  ASSERT_TRUE(p.ok()) << p.status().ToString();
  EXPECT_EQ(p->pending(), 3);
  EXPECT_EQ(p->done(), 0);

  // The same image again, replace or not: already known, nothing changes.
  StatusOr<v1::SubmitCropsResponse> again = Submit(admin.get(), {other}, {other_image}, {true});
  ASSERT_TRUE(again.ok()) << again.status().ToString();
  EXPECT_EQ(again->already_known(), 1);
  EXPECT_EQ(again->replaced(), 0);
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace visa::testing

// SubmitCrops' replace (visa.v1.SubmitCropsRequest.replace) against a real `visa serve`: a key
// stored with another image is rejected with advice a gRPC caller can follow; a writer may not
// replace (it would discard an audit); an admin's replace re-queues the key with the new image
// and drops the old audit; replace and plain crops mix in one stream; a replace while the old
// image's request is out is not undone by that request's answer.
#include <gtest/gtest.h>

#include <filesystem>
#include <string>
#include <thread>
#include <vector>

#include "storage/bank.h"
#include "storage/sample_records.h"
#include "tests/service_harness.h"
#include "tests/tooling/sim_process.h"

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

// The race: K is leased with image I1 and its request is out (the simulator answers after
// 1.5 s); an admin replaces K with I2. The answer for I1 arrives after the replace; its commit
// is fenced by the lease, so it is dropped and counted (worker.stale_answer), and I2, queued by
// the replace, is sent and stored: the bank ends with I2's audit, and the simulator saw both.
TEST(SubmitReplaceTest, AReplaceWhileTheOldImageIsLeasedIsNotUndoneByItsAnswer) {
  const std::string dir = MakeTempDir("submit_replace_race");
  std::vector<CropRecord> crops = WriteCropDataset(dir, 2);
  SimProcess sim = SimProcess::Start(VISA_SIM_BIN, {"--latency-ms", "1500"}, 31);
  ASSERT_TRUE(sim.ok()) << sim.error();
  ServerProcess server =
      ServerProcess::Start(dir, {"--vlm-endpoints", sim.base_url(), "--workers-drain-s", "10"});
  ASSERT_GT(server.port(), 0);
  auto admin = server.Client(TestRole::kAdmin);
  using Clock = std::chrono::steady_clock;

  StatusOr<v1::SubmitCropsResponse> first =
      Submit(admin.get(), {crops[0]}, {ImageOf(dir, crops[0])}, {false});
  ASSERT_TRUE(first.ok()) << first.status().ToString();
  ASSERT_EQ(first->accepted(), 1);
  auto until = Clock::now() + std::chrono::seconds(20);
  bool leased = false;
  while (!leased && Clock::now() < until) {
    StatusOr<v1::Progress> p = admin->GetProgress();
    leased = p.ok() && p->leased() == 1;
    if (!leased) std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  ASSERT_TRUE(leased) << server.log();

  CropRecord replacement = crops[1];
  replacement.audit_key = replacement.instance_token = crops[0].audit_key;
  StatusOr<v1::SubmitCropsResponse> replaced =
      Submit(admin.get(), {replacement}, {ImageOf(dir, crops[1])}, {true});
  ASSERT_TRUE(replaced.ok()) << replaced.status().ToString();
  ASSERT_EQ(replaced->replaced(), 1) << replaced->DebugString();
  ASSERT_TRUE(sim.Log().empty()) << "the first request must still be out at the replace";

  // Until the key holds an audit made after the replace, and nothing is queued or leased.
  StatusOr<AuditRecord> a = Status::NotFound("not yet");
  until = Clock::now() + std::chrono::seconds(30);
  for (;;) {
    StatusOr<v1::Progress> p = admin->GetProgress();
    a = admin->GetAudit(crops[0].audit_key);
    if (p.ok() && p->pending() == 0 && p->leased() == 0 && a.ok() && sim.Log().size() >= 2) break;
    ASSERT_LT(Clock::now(), until) << server.log();
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  EXPECT_EQ(a->crop.image_hash, crops[1].image_hash) << "the replace was undone";
  EXPECT_EQ(a->crop, replacement);
  std::vector<std::string> sent;
  for (const nlohmann::json& line : sim.Log()) sent.push_back(line["image_hash"]);
  EXPECT_EQ(sent, (std::vector<std::string>{crops[0].image_hash, crops[1].image_hash}))
      << "I1 once (the request out at the replace), then I2";
  EXPECT_NE(server.log().find("worker.stale_answer"), std::string::npos) << server.log();
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace visa::testing

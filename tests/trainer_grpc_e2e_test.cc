// The trainer's audit fetcher against a real `visa serve` over gRPC: the records a trainer
// gets are the records in the bank, missing keys are absent, a bad token is refused and the
// health check at open tells a bad token from a server that cannot be reached.
#include <gtest/gtest.h>

#include <chrono>
#include <filesystem>

#include "storage/bank.h"
#include "tests/service_harness.h"
#include "trainer/audit_fetcher.h"
#include "trainer/grpc_audit_source.h"

namespace {

TEST(TrainerGrpcTest, FetcherReadsTheServersAudits) {
  std::string dir = visa::testing::MakeTempDir("trainer-grpc");
  std::vector<visa::CropRecord> crops = visa::testing::WriteCropDataset(dir, 40);
  std::vector<visa::AuditRecord> audits;
  {
    visa::storage::BankOptions o;
    o.create_shards = 1;
    auto bank = visa::storage::Bank::Open(dir + "/bank", o);
    ASSERT_TRUE(bank.ok()) << bank.status().ToString();
    for (size_t i = 0; i < crops.size(); ++i) {
      audits.push_back(visa::testing::SampleAudit(crops[i], static_cast<int>(i)));
    }
    ASSERT_TRUE((*bank)->PutAudits(audits, visa::storage::ConflictPolicy::kReplace).ok());
  }
  visa::testing::ServerProcess server = visa::testing::ServerProcess::Start(dir);

  visa::client::ClientOptions o;
  o.server = server.address();
  o.token = visa::testing::TokenOf(visa::testing::TestRole::kReader);
  auto source = visa::trainer::GrpcAuditSource::Connect(o);
  ASSERT_TRUE(source.ok()) << source.status().ToString();
  EXPECT_TRUE((*source)->CheckServing().ok()) << (*source)->CheckServing().ToString();
  visa::trainer::AuditFetcher fetcher(std::move(source).value());

  std::vector<std::string> keys = {audits[3].key(), "no-such-instance", audits[17].key()};
  auto frame = fetcher.Fetch(keys);
  ASSERT_TRUE(frame.ok()) << frame.status().ToString();
  EXPECT_EQ(frame->size(), 2u);
  ASSERT_NE(frame->Find(audits[3].key()), nullptr);
  EXPECT_EQ(*frame->Find(audits[3].key()), audits[3]);
  EXPECT_EQ(*frame->Find(audits[17].key()), audits[17]);
  EXPECT_EQ(frame->Find("no-such-instance"), nullptr);

  o.token = "not-a-token";
  auto bad = visa::trainer::GrpcAuditSource::Connect(o);
  ASSERT_TRUE(bad.ok());
  EXPECT_EQ((*bad)->CheckServing().code(), visa::StatusCode::kUnauthenticated);
  std::vector<visa::AuditRecord> found;
  visa::Status s = (*bad)->BatchGet({audits[0].key()}, &found);
  EXPECT_TRUE(s.code() == visa::StatusCode::kUnauthenticated ||
              s.code() == visa::StatusCode::kPermissionDenied)
      << s.ToString();
  EXPECT_TRUE(found.empty());

  o.server = "127.0.0.1:1";  // nothing listens there
  o.token = visa::testing::TokenOf(visa::testing::TestRole::kReader);
  o.timeout = std::chrono::seconds(3);
  auto nowhere = visa::trainer::GrpcAuditSource::Connect(o);
  ASSERT_TRUE(nowhere.ok());
  EXPECT_EQ((*nowhere)->CheckServing().code(), visa::StatusCode::kUnavailable);
  std::filesystem::remove_all(dir);
}

}  // namespace

// The trainer's audit fetcher against a real `visa serve` over gRPC: the records a trainer
// gets are the records in the bank, missing keys are absent, a bad token is refused and the
// health check at open tells a bad token from a server that cannot be reached.
#include <gtest/gtest.h>

#include <chrono>
#include <filesystem>
#include <future>
#include <map>

#include "fetch/audit_fetcher.h"
#include "fetch/grpc_audit_source.h"
#include "storage/bank.h"
#include "storage/sample_records.h"
#include "tests/service_harness.h"
#include "trainer/test_util.h"
#include "trainer/visa_frame.h"

namespace {

// A bank of `n` audits of a generated crop dataset in dir/bank, for a ServerProcess on `dir`.
void WriteBank(const std::string& dir, int n, uint32_t shards,
               std::vector<visa::AuditRecord>* audits) {
  std::vector<visa::CropRecord> crops = visa::testing::WriteCropDataset(dir, n);
  visa::storage::BankOptions o;
  o.create_shards = shards;
  auto bank = visa::storage::Bank::Open(dir + "/bank", o);
  ASSERT_TRUE(bank.ok()) << bank.status().ToString();
  for (size_t i = 0; i < crops.size(); ++i) {
    audits->push_back(visa::storage::SampleAudit(crops[i], static_cast<int64_t>(i)));
  }
  ASSERT_TRUE((*bank)->PutAudits(*audits, visa::storage::ConflictPolicy::kReplace).ok());
}

TEST(TrainerGrpcTest, FetcherReadsTheServersAudits) {
  std::string dir = visa::testing::MakeTempDir("trainer-grpc");
  std::vector<visa::AuditRecord> audits;
  ASSERT_NO_FATAL_FAILURE(WriteBank(dir, 40, 1, &audits));
  visa::testing::ServerProcess server = visa::testing::ServerProcess::Start(dir);

  visa::client::ClientOptions o;
  o.server = server.address();
  o.token = visa::testing::TokenOf(visa::testing::TestRole::kReader);
  auto source = visa::fetch::GrpcAuditSource::Connect(o);
  ASSERT_TRUE(source.ok()) << source.status().ToString();
  EXPECT_TRUE((*source)->CheckServing().ok()) << (*source)->CheckServing().ToString();
  visa::fetch::AuditFetcher fetcher(std::move(source).value());

  std::vector<std::string> keys = {audits[3].key(), "no-such-instance", audits[17].key()};
  auto frame = fetcher.Fetch(keys);
  ASSERT_TRUE(frame.ok()) << frame.status().ToString();
  EXPECT_EQ(frame->size(), 2u);
  // By default the training view: the stored records with only what trainers read.
  ASSERT_NE(frame->Find(audits[3].key()), nullptr);
  EXPECT_EQ(*frame->Find(audits[3].key()),
            visa::testing::InView(audits[3], visa::v1::AUDIT_VIEW_TRAINING));
  EXPECT_EQ(*frame->Find(audits[17].key()),
            visa::testing::InView(audits[17], visa::v1::AUDIT_VIEW_TRAINING));
  EXPECT_TRUE(frame->Find(audits[3].key())->raw_response.empty());
  EXPECT_EQ(frame->Find("no-such-instance"), nullptr);
  // Asked for, the full records.
  auto full = visa::fetch::GrpcAuditSource::Connect(o, visa::v1::AUDIT_VIEW_FULL);
  ASSERT_TRUE(full.ok());
  std::vector<visa::AuditRecord> got;
  ASSERT_TRUE((*full)->BatchGet({audits[3].key()}, &got).ok());
  ASSERT_EQ(got.size(), 1u);
  EXPECT_EQ(got[0], audits[3]);

  o.token = "not-a-token";
  auto bad = visa::fetch::GrpcAuditSource::Connect(o);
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
  auto nowhere = visa::fetch::GrpcAuditSource::Connect(o);
  ASSERT_TRUE(nowhere.ok());
  EXPECT_EQ((*nowhere)->CheckServing().code(), visa::StatusCode::kUnavailable);
  std::filesystem::remove_all(dir);
}

// A fetch from a server that cannot be reached waits (retries) rather than failing, says so in
// one line, and ends when the fetcher is shut down: a fetcher's destructor never waits out
// retry_for.
TEST(TrainerGrpcTest, AnOutageIsLoggedOnceAndItsRetriesEndOnCancel) {
  visa::client::ClientOptions o;
  o.server = "127.0.0.1:1";  // nothing listens there
  o.token = visa::testing::TokenOf(visa::testing::TestRole::kReader);
  std::promise<void> logged;
  std::vector<std::string> lines;
  visa::fetch::RetryOptions retry;
  retry.retry_for = std::chrono::hours(1);
  retry.log = [&](const std::string& line) {
    lines.push_back(line);
    if (lines.size() == 1) logged.set_value();
  };
  auto source = visa::fetch::GrpcAuditSource::Connect(o, visa::v1::AUDIT_VIEW_TRAINING, retry);
  ASSERT_TRUE(source.ok());
  std::future<visa::Status> fetch = std::async(std::launch::async, [&] {
    std::vector<visa::AuditRecord> found;
    return (*source)->BatchGet({"k"}, &found);
  });
  logged.get_future().wait();
  (*source)->Cancel();
  visa::Status s = fetch.get();
  EXPECT_EQ(s.code(), visa::StatusCode::kUnavailable);
  EXPECT_NE(s.message().find("retries cancelled"), std::string::npos) << s.ToString();
  ASSERT_EQ(lines.size(), 1u);
  EXPECT_NE(lines[0].find("audit server 127.0.0.1:1 unreachable (UNAVAILABLE"), std::string::npos)
      << lines[0];
  EXPECT_NE(lines[0].find("retrying for up to 3600.0 s"), std::string::npos) << lines[0];
}

// The training view carries everything grounding and the losses read: one frame's losses and
// gradient from records fetched in the training view equal those from the full records.
TEST(TrainerGrpcTest, TheTrainingViewGivesTheSameLossesAsFullRecords) {
  namespace tr = visa::trainer;
  using visa::ObjectClass;
  std::string dir = visa::testing::MakeTempDir("trainer-grpc-view");
  std::vector<visa::AuditRecord> audits;
  ASSERT_NO_FATAL_FAILURE(WriteBank(dir, 6, 2, &audits));
  visa::testing::ServerProcess server = visa::testing::ServerProcess::Start(dir);

  // A small grid with one painted block per audited box.
  const tr::GridSpec grid{
      "small", {24, 24, 8}, {-6, -6, -2}, {0.5, 0.5, 0.5}, tr::OccupancyFrame::kEgo};
  std::vector<uint8_t> labels(grid.VoxelCount(), visa::kOccupancyFree);
  tr::Frame frame;
  frame.scene_token = "scene";
  frame.sample_token = "sample";
  frame.frame_index = 0;
  for (int b = 0; b < 4; ++b) {
    const ObjectClass cls = audits[b].crop.annotation_class.value_or(ObjectClass::kCar);
    const int x0 = 1 + 6 * b;
    for (int i = x0; i < x0 + 4; ++i)
      for (int j = 4; j < 9; ++j)
        for (int k = 1; k < 5; ++k) labels[grid.Flat(i, j, k)] = visa::OccupancyLabel(cls);
    const Eigen::Vector3d lo = grid.min + Eigen::Vector3d(x0, 4, 1).cwiseProduct(grid.voxel_size);
    tr::FrameBox box;
    box.instance_token = audits[b].key();
    box.box_index = b;
    box.cls = cls;
    box.box = tr::OrientedBox{
        lo + Eigen::Vector3d(1.0, 1.25, 1.0), {2.0, 2.5, 2.0}, Eigen::Quaterniond::Identity()};
    frame.boxes.push_back(box);
  }
  std::vector<double> logits =
      tr::testing::RandomLogits(static_cast<int>(grid.VoxelCount()), 18, /*seed=*/11, 1.5);
  tr::VisaOptions options;
  options.track_broadcast = true;  // the crops come from other samples than this frame

  auto run = [&](visa::v1::AuditView view) {
    visa::client::ClientOptions o;
    o.server = server.address();
    o.token = visa::testing::TokenOf(visa::testing::TestRole::kReader);
    auto source = visa::fetch::GrpcAuditSource::Connect(o, view);
    EXPECT_TRUE(source.ok());
    std::vector<visa::AuditRecord> got;
    std::vector<std::string> keys;
    for (const tr::FrameBox& b : frame.boxes) keys.push_back(b.instance_token);
    EXPECT_TRUE((*source)->BatchGet(keys, &got).ok());
    EXPECT_EQ(got.size(), keys.size());
    std::map<std::string, visa::AuditRecord> by_key;
    for (visa::AuditRecord& r : got) by_key[r.key()] = std::move(r);
    tr::AuditLookup lookup = [&by_key](const std::string& k) -> const visa::AuditRecord* {
      auto it = by_key.find(k);
      return it == by_key.end() ? nullptr : &it->second;
    };
    visa::StatusOr<tr::FrameResult> r = tr::ComputeVisaFrame(
        frame, grid, labels, tr::LogitsView::ChannelsLast(logits.data(), grid.VoxelCount(), 18),
        lookup, options);
    EXPECT_TRUE(r.ok()) << r.status().ToString();
    return r.ok() ? std::move(r).value() : tr::FrameResult();
  };
  const tr::FrameResult full = run(visa::v1::AUDIT_VIEW_FULL);
  const tr::FrameResult slim = run(visa::v1::AUDIT_VIEW_TRAINING);
  int audited = 0;
  for (const tr::FrameBoxReport& b : full.boxes) audited += b.audited ? 1 : 0;
  EXPECT_GE(audited, 3) << "the frame must exercise the audits";
  EXPECT_GT(full.losses.total, 0);
  EXPECT_EQ(slim.losses.total, full.losses.total);
  EXPECT_EQ(slim.losses.tax_boxes, full.losses.tax_boxes);
  EXPECT_EQ(slim.losses.graph_nodes, full.losses.graph_nodes);
  EXPECT_EQ(slim.grad.voxels, full.grad.voxels);
  EXPECT_EQ(slim.grad.values, full.grad.values);
  std::filesystem::remove_all(dir);
}

}  // namespace

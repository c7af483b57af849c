// The pipeline `visa serve` and `visa audit` share, on a real bank and a VLM simulator on
// loopback: a run records the crops it added to the queue as "enqueued" (a rerun that adds
// nothing records 0), a stop request ends the wait, a fill or VLM check that fails removes the
// bank this Open created and keeps one that existed.
#include "audit/audit_pipeline.h"

#include <gtest/gtest.h>

#include <atomic>
#include <filesystem>
#include <sstream>
#include <thread>

#include "audit/manifest_enqueuer.h"
#include "core/prompt.h"
#include "core/record_json.h"
#include "sim/painted_manifest.h"
#include "sim/vlm_sim_server.h"
#include "tests/tooling/counting_job.h"
#include "tests/tooling/subprocess.h"

namespace visa::audit {
namespace {

namespace fs = std::filesystem;

constexpr int kCrops = 4;

class AuditPipelineTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = testing::MakeTempDir("audit_pipeline");
    manifest_ = sim::WritePaintedManifest(dir_ + "/crops", kCrops);
    sim_ = std::make_unique<sim::VlmSimulator>(sim::SimOptions{});
    StatusOr<int> port = sim_->Bind();
    ASSERT_TRUE(port.ok()) << port.status().ToString();
    url_ = "http://127.0.0.1:" + std::to_string(*port) + "/v1";
    serving_ = std::thread([this] {
      sim_->Serve();
      served_ = true;
    });
  }
  void TearDown() override {
    // A Stop before the listener runs is lost (a test that never calls the simulator gets
    // here that fast): stop until Serve has returned.
    while (!served_) {
      sim_->Stop();
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    serving_.join();
    fs::remove_all(dir_);
  }

  // Audit's options: the manifest's crops queued by the fill, the simulator as the VLM.
  PipelineOptions Options(const std::string& vlm_url) {
    PipelineOptions o;
    o.bank_dir = dir_ + "/bank";
    o.bank.create_shards = 2;
    o.fill = [this](storage::Bank* bank) -> Status {
      ManifestEnqueuer q(bank, manifest_, {}, nullptr, [](std::string_view) {});
      std::istringstream lines(testing::ReadFile(manifest_));
      int64_t n = 0;
      for (std::string line; std::getline(lines, line);) {
        StatusOr<CropRecord> r = CropRecordFromJsonLine(line);
        if (!r.ok()) return r.status();
        VISA_RETURN_IF_ERROR(q.Add(std::move(r).value(), ++n));
      }
      return q.Finish().status();
    };
    vlm::VlmClientOptions v;
    v.endpoints.push_back({vlm_url, 4});
    v.model = "Qwen/Qwen3-VL-8B-Instruct";
    o.vlm = v;
    o.vlm_check = VlmCheck::kAfterFill;
    o.worker.prompt = AuditPrompt::Get().text;
    o.worker.prompt_version = AuditPrompt::Get().version;
    o.worker.read_image = QueuedCropReader(manifest_);
    o.run.model = v.model;
    o.run_record_required = true;
    return o;
  }

  // One whole run: open, start, wait until idle, finish. Returns the runs recorded.
  std::vector<storage::RunInfo> RunOnce() {
    StatusOr<std::unique_ptr<AuditPipeline>> p = AuditPipeline::Open(Options(url_));
    EXPECT_TRUE(p.ok()) << p.status().ToString();
    if (!p.ok()) return {};
    EXPECT_TRUE((*p)->Start().ok());
    EXPECT_FALSE((*p)->Wait(nullptr, /*until_idle=*/true));
    (*p)->Finish(std::chrono::seconds(10), std::chrono::seconds(1));
    StatusOr<std::vector<storage::RunInfo>> runs = (*p)->bank()->Runs();
    EXPECT_TRUE(runs.ok());
    return runs.ok() ? *runs : std::vector<storage::RunInfo>{};
  }

  std::string dir_, manifest_, url_;
  std::unique_ptr<sim::VlmSimulator> sim_;
  std::thread serving_;
  std::atomic<bool> served_{false};
};

// The enqueuer queues file-backed crops; a worker that cannot read their files (a server's:
// no read_image) fails each, saying what can send it, and sends nothing.
TEST_F(AuditPipelineTest, FileBackedCropsFailClearlyWhereNoReaderCanSendThem) {
  PipelineOptions o = Options(url_);
  o.worker.read_image = nullptr;
  StatusOr<std::unique_ptr<AuditPipeline>> p = AuditPipeline::Open(std::move(o));
  ASSERT_TRUE(p.ok()) << p.status().ToString();
  ASSERT_TRUE((*p)->Start().ok());
  EXPECT_FALSE((*p)->Wait(nullptr, /*until_idle=*/true));
  (*p)->Finish(std::chrono::seconds(10), std::chrono::seconds(1));
  EXPECT_EQ((*p)->counts().submitted, 0);
  EXPECT_EQ((*p)->bank()->CountsByState()->failed, kCrops);
  StatusOr<storage::ListPage> page = (*p)->bank()->List({}, "", 10);
  ASSERT_TRUE(page.ok());
  ASSERT_EQ(page->records.size(), static_cast<size_t>(kCrops));
  for (const AuditRecord& r : page->records) {
    EXPECT_NE(r.error.find("its image is not in the bank (`visa audit` queued it from its file)"),
              std::string::npos)
        << r.error;
  }
}

TEST_F(AuditPipelineTest, ARunRecordsTheCropsItAddedToTheQueue) {
  std::vector<storage::RunInfo> runs = RunOnce();
  ASSERT_EQ(runs.size(), 1u);
  EXPECT_EQ(runs[0].enqueued, kCrops);
  EXPECT_EQ(runs[0].committed, kCrops);
  EXPECT_GT(runs[0].ended_unix_ms, 0);
  // The same manifest again: every crop is known, nothing is queued or sent.
  runs = RunOnce();
  ASSERT_EQ(runs.size(), 2u);
  EXPECT_EQ(runs[1].enqueued, 0);
  EXPECT_EQ(runs[1].committed, 0);
}

TEST_F(AuditPipelineTest, AStopRequestEndsTheWaitAndTheDrainReleasesTheRest) {
  PipelineOptions o = Options(url_);
  o.worker.start_paused = true;  // nothing is audited: the queue never empties by itself
  StatusOr<std::unique_ptr<AuditPipeline>> p = AuditPipeline::Open(std::move(o));
  ASSERT_TRUE(p.ok()) << p.status().ToString();
  ASSERT_TRUE((*p)->Start().ok());
  visa::testing::CountingJob stop_at_third_poll(/*stop_at_poll=*/3);
  EXPECT_TRUE((*p)->Wait(&stop_at_third_poll, /*until_idle=*/true));
  (*p)->Finish(std::chrono::seconds(1), std::chrono::seconds(1));
  StatusOr<storage::StateCounts> c = (*p)->bank()->CountsByState();
  ASSERT_TRUE(c.ok());
  EXPECT_EQ(c->pending, kCrops);
  EXPECT_EQ(c->leased, 0);
}

TEST_F(AuditPipelineTest, AFailedVlmCheckRemovesOnlyABankThisOpenCreated) {
  const std::string wrong = url_.substr(0, url_.size() - 3);  // no /v1: GET /models is a 404
  AuditPipeline::Step step = AuditPipeline::Step::kNone;
  StatusOr<std::unique_ptr<AuditPipeline>> p = AuditPipeline::Open(Options(wrong), &step);
  ASSERT_FALSE(p.ok());
  EXPECT_EQ(step, AuditPipeline::Step::kVlm);
  EXPECT_FALSE(fs::exists(dir_ + "/bank")) << "the bank created for the run is gone";
  // A bank that was there before keeps what it holds.
  ASSERT_EQ(RunOnce().size(), 1u);
  p = AuditPipeline::Open(Options(wrong), &step);
  ASSERT_FALSE(p.ok());
  EXPECT_EQ(step, AuditPipeline::Step::kVlm);
  storage::BankOptions ro;
  ro.read_only = true;
  StatusOr<std::unique_ptr<storage::Bank>> bank = storage::Bank::Open(dir_ + "/bank", ro);
  ASSERT_TRUE(bank.ok()) << bank.status().ToString();
  StatusOr<storage::StateCounts> c = (*bank)->CountsByState();
  ASSERT_TRUE(c.ok());
  EXPECT_EQ(c->done, kCrops);
}

TEST_F(AuditPipelineTest, AMissingBankIsNotFoundFromTheBankStep) {
  fs::create_directories(dir_ + "/bank");  // a directory, but no bank in it
  PipelineOptions o = Options(url_);
  o.bank.create_shards = 0;
  o.bank_name = "--bank";
  AuditPipeline::Step step = AuditPipeline::Step::kNone;
  StatusOr<std::unique_ptr<AuditPipeline>> p = AuditPipeline::Open(std::move(o), &step);
  ASSERT_FALSE(p.ok());
  EXPECT_EQ(step, AuditPipeline::Step::kBank);
  EXPECT_EQ(p.status().code(), StatusCode::kNotFound);
  EXPECT_NE(p.status().message().find("--bank " + dir_ + "/bank"), std::string::npos)
      << p.status().message();
}

}  // namespace
}  // namespace visa::audit

// WatchProgress against an AuditServer in this process over loopback gRPC, with the SQL its
// bank runs observed (storage's statement trace): the progress count runs once per tick for
// every watcher, and never where opening a stream waits for it.
#include <grpcpp/grpcpp.h>
#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <filesystem>
#include <iostream>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "core/mutex.h"
#include "grpc/health/v1/health.grpc.pb.h"
#include "server/audit_server.h"
#include "storage/sqlite_db.h"
#include "storage/test_bank.h"
#include "tests/tooling/subprocess.h"
#include "visa/v1/audit_service.grpc.pb.h"

namespace visa::server {
namespace {

using Clock = std::chrono::steady_clock;

bool IsProgressCount(std::string_view sql) {
  return sql.find("count(*) FROM items GROUP BY state") != std::string_view::npos;
}

// Counts the progress count queries of every bank connection opened while it lives, and can
// hold them (the thread that runs one waits in it until Release).
class CountQueries {
 public:
  CountQueries() {
    storage::internal::SetSqlObserverForTesting([this](std::string_view sql) {
      if (!IsProgressCount(sql)) return;
      queries_.fetch_add(1);
      MutexLock lock(&mu_);
      while (hold_) {
        ++held_;
        cv_.NotifyAll();
        cv_.Wait(&mu_);
        --held_;
      }
    });
  }
  ~CountQueries() {
    Release();
    storage::internal::SetSqlObserverForTesting(nullptr);
  }
  int64_t queries() const { return queries_.load(); }
  void Hold() VISA_EXCLUDES(mu_) {
    MutexLock lock(&mu_);
    hold_ = true;
  }
  // Whether a query was held within 20 s.
  bool WaitUntilOneIsHeld() VISA_EXCLUDES(mu_) {
    MutexLock lock(&mu_);
    const auto until = Clock::now() + std::chrono::seconds(20);
    while (held_ == 0 && Clock::now() < until) cv_.WaitUntil(&mu_, until);
    return held_ > 0;
  }
  void Release() VISA_EXCLUDES(mu_) {
    MutexLock lock(&mu_);
    hold_ = false;
    cv_.NotifyAll();
  }

 private:
  std::atomic<int64_t> queries_{0};
  Mutex mu_;
  CondVar cv_;
  bool hold_ VISA_GUARDED_BY(mu_) = false;
  int held_ VISA_GUARDED_BY(mu_) = 0;
};

// A bank and an AuditServer on it (every caller admin, no token).
class ProgressWatchTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = testing::MakeTempDir("progress_watch");
    bank_ = storage::OpenTestBank(dir_ + "/bank", 1);
    ASSERT_NE(bank_, nullptr);
    tokens_.set_allow_unauthenticated(true);
    config::ServeConfig cfg;
    cfg.listen = "127.0.0.1:0";
    auto s = AuditServer::Start(cfg, bank_.get(), &tokens_, nullptr);
    ASSERT_TRUE(s.ok()) << s.status().ToString();
    server_ = std::move(*s);
    channel_ = grpc::CreateChannel("127.0.0.1:" + std::to_string(server_->port()),
                                   grpc::InsecureChannelCredentials());
    stub_ = v1::AuditService::NewStub(channel_);
  }
  void TearDown() override {
    if (server_) server_->Shutdown(std::chrono::milliseconds(100));
    server_.reset();
    bank_.reset();
    std::filesystem::remove_all(dir_);
  }

  CountQueries counter_;  // before the bank: it sees the connections the bank opens
  std::string dir_;
  std::unique_ptr<storage::Bank> bank_;
  TokenTable tokens_;
  std::unique_ptr<AuditServer> server_;
  std::shared_ptr<grpc::Channel> channel_;
  std::unique_ptr<v1::AuditService::Stub> stub_;
};

struct Watch {
  grpc::ClientContext ctx;
  std::unique_ptr<grpc::ClientReader<v1::WatchProgressResponse>> reader;
  v1::WatchProgressResponse msg;
};

std::unique_ptr<Watch> OpenWatch(v1::AuditService::Stub* stub, int interval_ms) {
  auto w = std::make_unique<Watch>();
  w->ctx.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(60));
  v1::WatchProgressRequest req;
  req.set_interval_ms(interval_ms);
  w->reader = stub->WatchProgress(&w->ctx, req);
  return w;
}

// Before: each watcher ran its own count query at each of its messages (on a 400k-row bank,
// 600 watchers took BatchGetAudits' worst latency from 32 ms to 7.9 s). Now one query per tick
// serves every watcher: 20 watchers reading 5 messages each cost about 5 queries, not 100.
TEST_F(ProgressWatchTest, ProgressIsCountedOncePerTickWhateverTheNumberOfWatchers) {
  constexpr int kWatchers = 20, kMessages = 5;
  std::vector<std::unique_ptr<Watch>> watches;
  for (int i = 0; i < kWatchers; ++i) {
    watches.push_back(OpenWatch(stub_.get(), 100));
    ASSERT_TRUE(watches.back()->reader->Read(&watches.back()->msg)) << "watcher " << i;
  }
  const int64_t before = counter_.queries();
  std::vector<std::thread> readers;
  std::atomic<int64_t> messages{0};
  for (auto& w : watches) {
    readers.emplace_back([&w, &messages] {
      for (int k = 0; k < kMessages && w->reader->Read(&w->msg); ++k) messages.fetch_add(1);
    });
  }
  for (auto& t : readers) t.join();
  const int64_t queries = counter_.queries() - before;
  ASSERT_EQ(messages.load(), kWatchers * kMessages);
  std::cout << queries << " count queries for " << messages.load() << " messages of " << kWatchers
            << " watchers\n";
  EXPECT_LE(queries * 4, messages.load())
      << queries << " count queries for " << messages.load() << " messages";
  EXPECT_GE(server_->progress_queries(), 1);
  for (auto& w : watches) w->ctx.TryCancel();
  for (auto& w : watches) (void)w->reader->Finish();
}

// Before: the queries ran on the Ticker's thread under the mutex that opening and closing a
// stream takes, so a slow count stalled every stream's open and close, and every watching
// stream (Health.Watch too). Now a held count query stalls only the figures: a Health.Watch
// opened meanwhile gets its first message, watchers open and close.
TEST_F(ProgressWatchTest, OpeningAndClosingStreamsDoesNotWaitForAProgressQuery) {
  std::unique_ptr<Watch> first = OpenWatch(stub_.get(), 100);
  ASSERT_TRUE(first->reader->Read(&first->msg));
  counter_.Hold();
  ASSERT_TRUE(counter_.WaitUntilOneIsHeld()) << "no progress query ran while watching";

  // While the query is held: watchers open and go, and a Health.Watch answers.
  for (int i = 0; i < 5; ++i) {
    std::unique_ptr<Watch> w = OpenWatch(stub_.get(), 100);
    w->ctx.TryCancel();
    (void)w->reader->Finish();
  }
  auto health = grpc::health::v1::Health::NewStub(channel_);
  grpc::ClientContext hctx;
  hctx.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(10));
  auto hreader = health->Watch(&hctx, grpc::health::v1::HealthCheckRequest());
  grpc::health::v1::HealthCheckResponse h;
  const bool answered = hreader->Read(&h);
  counter_.Release();
  EXPECT_TRUE(answered) << "Health.Watch waited for the held progress query";
  EXPECT_EQ(h.status(), grpc::health::v1::HealthCheckResponse::SERVING);
  hctx.TryCancel();
  (void)hreader->Finish();
  EXPECT_TRUE(first->reader->Read(&first->msg)) << "the figures did not come back";
  first->ctx.TryCancel();
  (void)first->reader->Finish();
}

}  // namespace
}  // namespace visa::server

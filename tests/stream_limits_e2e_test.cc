// What one client's open streams may cost the others, against a real `visa serve` over loopback
// gRPC: SubmitCrops slots shared per token (admins apart), idle submit streams closed, a paused
// stream's crops queued before it ends, a vanished client's connection dropped by keepalive;
// WatchProgress watchers capped per token.
#include <arpa/inet.h>
#include <grpcpp/grpcpp.h>
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <atomic>

#include <chrono>
#include <filesystem>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "proto_convert/proto_convert.h"
#include "tests/service_harness.h"
#include "visa/v1/audit_service.grpc.pb.h"

namespace visa::testing {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

// One SubmitCrops stream opened with the raw stub (kept open until Finish). Movable: gRPC
// holds the addresses of the context and the summary, which stay where they are.
struct RawStream {
  std::unique_ptr<grpc::ClientContext> ctx = std::make_unique<grpc::ClientContext>();
  std::unique_ptr<v1::SubmitCropsResponse> summary = std::make_unique<v1::SubmitCropsResponse>();
  std::unique_ptr<grpc::ClientWriter<v1::SubmitCropsRequest>> writer;
  grpc::Status Finish() {
    writer->WritesDone();
    return writer->Finish();
  }
};

RawStream OpenRawSubmit(v1::AuditService::Stub* stub, const std::string& token) {
  RawStream s;
  s.ctx->AddMetadata("authorization", "Bearer " + token);
  s.ctx->set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(90));
  s.writer = stub->SubmitCrops(s.ctx.get(), s.summary.get());
  return s;
}

v1::SubmitCropsRequest CropMessage(const std::string& dir, const CropRecord& c) {
  v1::SubmitCropsRequest m;
  proto_convert::ToProto(c, m.mutable_record());
  m.set_image(ReadFile(dir + "/" + c.image_path));
  return m;
}

// Polls GetProgress until `total` crops are queued or 20 s pass; returns the last total seen.
int64_t WaitForQueued(client::AuditClient* reader, int64_t total) {
  int64_t seen = -1;
  for (auto until = Clock::now() + std::chrono::seconds(20); Clock::now() < until;) {
    StatusOr<v1::Progress> p = reader->GetProgress();
    if (p.ok()) seen = p->total();
    if (seen >= total) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  return seen;
}

// A TCP relay on loopback to `port` for one connection, which Freeze turns into a peer that has
// vanished: the connection stays open, nothing more passes either way (as when a client's
// machine drops off the network).
class FreezableRelay {
 public:
  explicit FreezableRelay(int port) : target_(port) {
    listener_ = socket(AF_INET, SOCK_STREAM, 0);
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    socklen_t len = sizeof a;
    if (bind(listener_, reinterpret_cast<sockaddr*>(&a), sizeof a) != 0 ||
        listen(listener_, 1) != 0 ||
        getsockname(listener_, reinterpret_cast<sockaddr*>(&a), &len) != 0) {
      ADD_FAILURE() << "relay: cannot listen";
      return;
    }
    port_ = ntohs(a.sin_port);
    thread_ = std::thread([this] { Run(); });
  }
  ~FreezableRelay() {
    stop_ = true;
    if (thread_.joinable()) thread_.join();
    for (int fd : {listener_, client_, server_}) {
      if (fd >= 0) close(fd);
    }
  }
  int port() const { return port_; }
  void Freeze() { frozen_ = true; }

 private:
  void Run() {
    pollfd l{listener_, POLLIN, 0};
    while (!stop_ && poll(&l, 1, 50) <= 0) {
    }
    if (stop_) return;
    client_ = accept(listener_, nullptr, nullptr);
    server_ = socket(AF_INET, SOCK_STREAM, 0);
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    a.sin_port = htons(static_cast<uint16_t>(target_));
    if (connect(server_, reinterpret_cast<sockaddr*>(&a), sizeof a) != 0) return;
    char buf[65536];
    while (!stop_) {
      if (frozen_) {
        std::this_thread::sleep_for(std::chrono::milliseconds(20));
        continue;
      }
      pollfd p[2] = {{client_, POLLIN, 0}, {server_, POLLIN, 0}};
      if (poll(p, 2, 50) <= 0) continue;
      for (int i = 0; i < 2; ++i) {
        if ((p[i].revents & (POLLIN | POLLHUP)) == 0) continue;
        ssize_t n = read(p[i].fd, buf, sizeof buf);
        if (n <= 0) return;
        if (write(i == 0 ? server_ : client_, buf, static_cast<size_t>(n)) != n) return;
      }
    }
  }

  const int target_;
  int port_ = 0;
  int listener_ = -1, client_ = -1, server_ = -1;
  std::atomic<bool> stop_{false}, frozen_{false};
  std::thread thread_;
};

class StreamLimitsTest : public ::testing::Test {
 protected:
  void SetUp() override { dir_ = MakeTempDir("stream_limits"); }
  void TearDown() override { fs::remove_all(dir_); }
  std::string dir_;
};

// Before: eight idle streams of one writer took every slot (limits.max_submit_streams = 8) and
// every other writer, admins too, was RESOURCE_EXHAUSTED while they stayed open. Now one token
// holds at most limits.max_submit_streams_per_token (4) of them, the writers together at most
// 8, and an admin gets in when the writers hold all 8.
TEST_F(StreamLimitsTest, OneTokenAtItsShareLeavesRoomForOtherTokensAndAdmins) {
  std::vector<CropRecord> crops = WriteCropDataset(dir_, 16);
  ServerProcess s = ServerProcess::Start(dir_);
  ASSERT_GT(s.port(), 0);
  auto channel = grpc::CreateChannel(s.address(), grpc::InsecureChannelCredentials());
  auto stub = v1::AuditService::NewStub(channel);
  auto reader = s.Client(TestRole::kReader);
  // Writer 0 asks for 8 streams, writer 1 for 4; each stream sends one crop, so that the ones
  // the server took are known to be open (their crops queued) before the next token asks.
  std::vector<RawStream> first, second;
  size_t next_crop = 0;
  for (int i = 0; i < 8; ++i) {
    first.push_back(OpenRawSubmit(stub.get(), WriterTokenOf(0)));
    first.back().writer->Write(CropMessage(dir_, crops[next_crop++]));
  }
  EXPECT_EQ(WaitForQueued(reader.get(), 4), 4);
  for (int i = 0; i < 4; ++i) {
    second.push_back(OpenRawSubmit(stub.get(), WriterTokenOf(1)));
    second.back().writer->Write(CropMessage(dir_, crops[next_crop++]));
  }
  EXPECT_EQ(WaitForQueued(reader.get(), 8), 8);
  // The writers hold 8 slots: a third writer waits for one; an admin does not.
  RawStream third = OpenRawSubmit(stub.get(), WriterTokenOf(2));
  RawStream admin = OpenRawSubmit(stub.get(), TokenOf(TestRole::kAdmin));
  ASSERT_TRUE(admin.writer->Write(CropMessage(dir_, crops[next_crop++])));
  grpc::Status st = admin.Finish();
  EXPECT_TRUE(st.ok()) << st.error_message();
  EXPECT_EQ(admin.summary->accepted(), 1);
  st = third.Finish();
  EXPECT_EQ(st.error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED) << st.error_message();
  EXPECT_NE(st.error_message().find("8 streams are open already (limits.max_submit_streams)"),
            std::string::npos)
      << st.error_message();

  int ok = 0, over_share = 0;
  for (RawStream& r : first) {
    st = r.Finish();
    if (st.ok()) {
      ++ok;
      EXPECT_EQ(r.summary->accepted(), 1);
    } else {
      EXPECT_EQ(st.error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED) << st.error_message();
      EXPECT_NE(st.error_message().find("limits.max_submit_streams_per_token"), std::string::npos)
          << st.error_message();
      ++over_share;
    }
  }
  EXPECT_EQ(ok, 4);
  EXPECT_EQ(over_share, 4);
  for (RawStream& r : second) {
    st = r.Finish();
    EXPECT_TRUE(st.ok()) << st.error_message();
  }
  // Every slot is free again.
  RawStream after = OpenRawSubmit(stub.get(), WriterTokenOf(2));
  ASSERT_TRUE(after.writer->Write(CropMessage(dir_, crops[next_crop++])));
  st = after.Finish();
  EXPECT_TRUE(st.ok()) << st.error_message();
}

// Before: a stream that sent three crops and then nothing held them (and its slot) until it
// ended, which it never had to. Now its crops are queued while it is open, and after
// limits.submit_idle_timeout_s without a message the server closes it with DEADLINE_EXCEEDED,
// saying what it queued; its slot is free again (one per token here). A stream that keeps
// sending within the timeout stays open.
TEST_F(StreamLimitsTest, APausedStreamsCropsAreQueuedAndAnIdleStreamIsClosed) {
  std::vector<CropRecord> crops = WriteCropDataset(dir_, 12);
  ServerProcess s = ServerProcess::Start(
      dir_, {"--limits-submit-idle-timeout-s", "3", "--limits-max-submit-streams-per-token", "1"});
  ASSERT_GT(s.port(), 0);
  auto channel = grpc::CreateChannel(s.address(), grpc::InsecureChannelCredentials());
  auto stub = v1::AuditService::NewStub(channel);
  auto reader = s.Client(TestRole::kReader);

  // Three crops (fewer than a first batch), then a pause: they are queued before the end.
  RawStream idle = OpenRawSubmit(stub.get(), WriterTokenOf(0));
  for (int i = 0; i < 3; ++i) ASSERT_TRUE(idle.writer->Write(CropMessage(dir_, crops[i])));
  EXPECT_EQ(WaitForQueued(reader.get(), 3), 3) << "the open stream's crops are not queued";
  grpc::Status st = idle.writer->Finish();  // returns once the server has closed the stream
  EXPECT_EQ(st.error_code(), grpc::StatusCode::DEADLINE_EXCEEDED) << st.error_message();
  EXPECT_NE(st.error_message().find("limits.submit_idle_timeout_s"), std::string::npos)
      << st.error_message();
  EXPECT_NE(st.error_message().find("of the 3 crops it sent, 3 are queued"), std::string::npos)
      << st.error_message();
  StatusOr<v1::Progress> p = reader->GetProgress();
  ASSERT_TRUE(p.ok());
  EXPECT_EQ(p->pending(), 3);

  // The token's one slot is free again; a stream that sends every 0.5 s is not idle.
  RawStream busy = OpenRawSubmit(stub.get(), WriterTokenOf(0));
  for (int i = 3; i < 12; ++i) {
    ASSERT_TRUE(busy.writer->Write(CropMessage(dir_, crops[i]))) << "crop " << i;
    std::this_thread::sleep_for(std::chrono::milliseconds(500));
  }
  st = busy.Finish();
  ASSERT_TRUE(st.ok()) << st.error_message();
  EXPECT_EQ(busy.summary->received(), 9);
  EXPECT_EQ(busy.summary->accepted(), 9);
  EXPECT_EQ(reader->GetProgress()->total(), 12);
}

// Before: a client whose connection went half-open (its machine gone, no FIN) held its
// SubmitCrops streams, and their slots, for ever: the server never pinged it. Now the server's
// keepalive ping goes unanswered, the connection is dropped, and the slot is free again (the
// idle timeout is far away here: the keepalive frees it).
TEST_F(StreamLimitsTest, AVanishedClientsStreamsAreDroppedByKeepalive) {
  std::vector<CropRecord> crops = WriteCropDataset(dir_, 2);
  ServerProcess s =
      ServerProcess::Start(dir_, {"--server-keepalive-time-s", "1", "--server-keepalive-timeout-s",
                                  "1", "--limits-max-submit-streams-per-token", "1",
                                  "--limits-submit-idle-timeout-s", "3600"});
  ASSERT_GT(s.port(), 0);
  FreezableRelay relay(s.port());
  auto far = v1::AuditService::NewStub(grpc::CreateChannel(
      "127.0.0.1:" + std::to_string(relay.port()), grpc::InsecureChannelCredentials()));
  RawStream held = OpenRawSubmit(far.get(), WriterTokenOf(0));
  ASSERT_TRUE(held.writer->Write(CropMessage(dir_, crops[0])));
  auto reader = s.Client(TestRole::kReader);
  ASSERT_EQ(WaitForQueued(reader.get(), 1), 1);  // the stream is open, through the relay
  relay.Freeze();
  auto near = v1::AuditService::NewStub(
      grpc::CreateChannel(s.address(), grpc::InsecureChannelCredentials()));
  grpc::Status st;
  for (auto until = Clock::now() + std::chrono::seconds(30); Clock::now() < until;) {
    RawStream again = OpenRawSubmit(near.get(), WriterTokenOf(0));
    again.writer->Write(CropMessage(dir_, crops[1]));
    st = again.Finish();
    if (st.ok()) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(200));
  }
  EXPECT_TRUE(st.ok()) << "the vanished client still holds its slot: " << st.error_message();
  held.ctx->TryCancel();
}

struct RawWatch {
  std::unique_ptr<grpc::ClientContext> ctx = std::make_unique<grpc::ClientContext>();
  std::unique_ptr<grpc::ClientReader<v1::WatchProgressResponse>> reader;
  v1::WatchProgressResponse msg;
};

RawWatch OpenRawWatch(v1::AuditService::Stub* stub, const std::string& token) {
  RawWatch w;
  w.ctx->AddMetadata("authorization", "Bearer " + token);
  w.ctx->set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(60));
  v1::WatchProgressRequest req;
  req.set_interval_ms(100);
  w.reader = stub->WatchProgress(w.ctx.get(), req);
  return w;
}

// Before: any number of WatchProgress streams per token (each ran its own count query; 600 took
// BatchGetAudits' worst latency to 7.9 s). Now a token holds at most
// limits.max_watchers_per_token; one more is RESOURCE_EXHAUSTED naming the limit and the way
// out, other tokens are not affected, and a cancelled watcher gives its place back.
TEST_F(StreamLimitsTest, OneTokenHoldsAtMostItsShareOfWatchers) {
  ServerProcess s = ServerProcess::Start(dir_, {"--limits-max-watchers-per-token", "3"});
  ASSERT_GT(s.port(), 0);
  auto channel = grpc::CreateChannel(s.address(), grpc::InsecureChannelCredentials());
  auto stub = v1::AuditService::NewStub(channel);
  const std::string reader = TokenOf(TestRole::kReader);
  std::vector<RawWatch> open;
  for (int i = 0; i < 3; ++i) {
    open.push_back(OpenRawWatch(stub.get(), reader));
    ASSERT_TRUE(open.back().reader->Read(&open.back().msg)) << "watcher " << i;
  }
  RawWatch refused = OpenRawWatch(stub.get(), reader);
  EXPECT_FALSE(refused.reader->Read(&refused.msg));
  grpc::Status st = refused.reader->Finish();
  EXPECT_EQ(st.error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED) << st.error_message();
  EXPECT_NE(st.error_message().find("limits.max_watchers_per_token"), std::string::npos)
      << st.error_message();
  EXPECT_NE(st.error_message().find("GetProgress"), std::string::npos) << st.error_message();
  // Another token watches; a cancelled watcher's place is free again.
  RawWatch other = OpenRawWatch(stub.get(), TokenOf(TestRole::kAdmin));
  EXPECT_TRUE(other.reader->Read(&other.msg));
  open[0].ctx->TryCancel();
  (void)open[0].reader->Finish();
  bool again = false;
  for (auto until = Clock::now() + std::chrono::seconds(20); !again && Clock::now() < until;) {
    RawWatch w = OpenRawWatch(stub.get(), reader);
    again = w.reader->Read(&w.msg);
    w.ctx->TryCancel();
    (void)w.reader->Finish();
    if (!again) std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  EXPECT_TRUE(again) << "the cancelled watcher's place did not come back";
  for (RawWatch* w : {&open[1], &open[2], &other}) {
    w->ctx->TryCancel();
    (void)w->reader->Finish();
  }
}

}  // namespace
}  // namespace visa::testing

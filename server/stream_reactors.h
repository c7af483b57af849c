// Reactors the services share, on gRPC's callback API: a unary call finished with a Status, a
// server stream that ends at once with a Status (a refused stream), and a server stream that
// sends a message at an interval, driven by the shared Ticker (WatchProgress, Health.Watch).
//
//   if (!s.ok()) return new FinishedWriter<v1::WatchProgressResponse>(s);
//   return new WatchWriter<v1::WatchProgressResponse>(&ticker, interval, [this](Msg* m,
//   bool* send) {
//     *send = board.Latest(since, &status, m->mutable_progress());   // quick: no query here
//     return status;
//   }, [this] { board.Unsubscribe(interval); });
//
// Ownership: gRPC holds each stream reactor until its OnDone, which deletes it.
// Thread safety: a reactor's callbacks and its ticks may run on different threads at once; the
// state they share is under the reactor's mutex, and every hand-over to gRPC goes through
// grpc_handoff.h.
#ifndef VISA_SERVER_STREAM_REACTORS_H_
#define VISA_SERVER_STREAM_REACTORS_H_

#include <grpcpp/grpcpp.h>

#include <chrono>
#include <cstdint>
#include <functional>
#include <utility>

#include "core/mutex.h"
#include "core/status.h"
#include "server/grpc_edge.h"
#include "server/grpc_handoff.h"
#include "server/ticker.h"

namespace visa::server {

// Finishes a unary call with `s` (OK or not).
inline grpc::ServerUnaryReactor* FinishUnary(grpc::CallbackServerContext* ctx, const Status& s) {
  grpc::ServerUnaryReactor* r = ctx->DefaultReactor();
  r->Finish(ToGrpcStatus(s));
  return r;
}

// A server stream with nothing to send: finishes at once with `s`.
template <typename Msg>
class FinishedWriter final : public grpc::ServerWriteReactor<Msg> {
 public:
  explicit FinishedWriter(const Status& s) {
    HandOffToGrpc(this);
    this->Finish(ToGrpcStatus(s));
  }
  void OnDone() override {
    TakeBackFromGrpc(this);
    delete this;
  }
};

// A server stream that sends `fill`'s message every `interval` (the first at once) until the
// client cancels or its deadline passes. `fill` sets *send = false to skip a tick (it is asked
// again at the next one). `done` (when given) runs once the stream is over, in OnDone.
template <typename Msg>
class WatchWriter final : public grpc::ServerWriteReactor<Msg> {
 public:
  using Clock = std::chrono::steady_clock;
  using Fill = std::function<Status(Msg*, bool* send)>;
  WatchWriter(Ticker* ticker, std::chrono::milliseconds interval, Fill fill,
              std::function<void()> done = nullptr)
      : ticker_(ticker),
        interval_(interval),
        fill_(std::move(fill)),
        done_(std::move(done)),
        next_(Clock::now()) {
    id_ = ticker_->Add([this](Clock::time_point now) { Tick(now); });
    HandOffToGrpc(this);  // returned to gRPC, whose threads call OnCancel and OnDone
  }
  void OnWriteDone(bool ok) override VISA_EXCLUDES(mu_) {
    TakeBackFromGrpc(this);
    MutexLock lock(&mu_);
    writing_ = false;
    if (!ok) FinishLocked(grpc::Status(grpc::StatusCode::CANCELLED, "write failed"));
  }
  void OnCancel() override VISA_EXCLUDES(mu_) {
    TakeBackFromGrpc(this);
    MutexLock lock(&mu_);
    FinishLocked(grpc::Status(grpc::StatusCode::CANCELLED, "cancelled"));
  }
  void OnDone() override {
    TakeBackFromGrpc(this);
    ticker_->Remove(id_);
    if (done_) done_();
    delete this;
  }

 private:
  void Tick(Clock::time_point now) VISA_EXCLUDES(mu_) {
    MutexLock lock(&mu_);
    if (finished_ || writing_ || now < next_) return;
    bool send = true;
    Status s = fill_(&msg_, &send);
    if (!s.ok()) {
      FinishLocked(ToGrpcStatus(s));
      return;
    }
    if (!send) return;
    next_ = now + interval_;
    writing_ = true;
    HandOffToGrpc(this);
    this->StartWrite(&msg_);
  }
  void FinishLocked(const grpc::Status& s) VISA_REQUIRES(mu_) {
    if (finished_) return;
    finished_ = true;
    HandOffToGrpc(this);
    this->Finish(s);
  }

  Ticker* const ticker_;
  const std::chrono::milliseconds interval_;
  const Fill fill_;
  const std::function<void()> done_;
  uint64_t id_ = 0;
  Mutex mu_;
  Msg msg_ VISA_GUARDED_BY(mu_);  // gRPC reads it while writing_
  Clock::time_point next_ VISA_GUARDED_BY(mu_);
  bool writing_ VISA_GUARDED_BY(mu_) = false;
  bool finished_ VISA_GUARDED_BY(mu_) = false;
};

}  // namespace visa::server

#endif  // VISA_SERVER_STREAM_REACTORS_H_

// SubmitCrops: reads crops, checks each, queues them in batches. Raw: each message is parsed
// here, so that one that is no visa.v1.SubmitCropsRequest ends the stream with INVALID_ARGUMENT
// (gRPC's own parse failure looks like the end of the stream).
//
// The chain of one stream: StartRead -> OnReadDone -> the image check on the pool (Checked) ->
// StartRead ..., so one thread at a time works on the stream's crops. The shared Ticker adds
// two things while the stream waits for its client's next message: crops held in the batch are
// queued once it has waited kSubmitLinger (a paused stream's crops are in the bank's queue, not
// in this reactor), and a stream that has waited limits.submit_idle_timeout_s is closed
// (DEADLINE_EXCEEDED, after queuing what it holds). Either runs on the pool as a flush that owns
// the batch while the read is out; a read that completes meanwhile is parked and handed on
// when the flush is done.
#include "server/submit_reactor.h"

#include <atomic>
#include <chrono>

#include "core/mutex.h"
#include "server/audit_service.h"
#include "server/crop_intake.h"
#include "server/grpc_edge.h"
#include "server/grpc_handoff.h"

namespace visa::server {
namespace {

using Clock = std::chrono::steady_clock;

constexpr size_t kSubmitBatchCrops = 64;
// A stream's first batch is queued at this size: an idle server starts auditing while the rest
// of the batch arrives (64 crops checked one after another took some 10 ms).
constexpr size_t kFirstSubmitBatchCrops = 4;
// Crops held while the stream has waited this long for its client are queued (at the next
// tick: within about 0.1 s of the pause). A client that keeps sending fills whole batches.
constexpr auto kSubmitLinger = std::chrono::milliseconds(20);
constexpr int kMaxListedRejections = 1000;

}  // namespace

class SubmitReactor final : public grpc::ServerReadReactor<grpc::ByteBuffer> {
 public:
  SubmitReactor(AuditServiceImpl* service, grpc::CallbackServerContext* ctx,
                grpc::ByteBuffer* response)
      : service_(service),
        response_(response),
        idle_timeout_(std::chrono::seconds(service->limits_.submit_idle_timeout_s)) {
    Status s = AuthorizeCall(*ctx, *service->tokens_, Role::kWriter, &caller_);
    if (s.ok()) {
      // Replacing a stored image discards its audit: an admin's call only (per crop).
      may_replace_ = AuthorizeCall(*ctx, *service->tokens_, Role::kAdmin).ok();
      s = service->submit_slots_.Take(caller_, may_replace_);
      counted_ = s.ok();
    }
    if (!s.ok()) {
      FinishWith(s);
      return;
    }
    tick_id_ = service->ticker_.Add([this](Clock::time_point now) { Tick(now); });
    ReadNext();
  }

  void OnReadDone(bool ok) override VISA_EXCLUDES(mu_) {
    TakeBackFromGrpc(this);
    {
      MutexLock lock(&mu_);
      reading_ = false;
      if (finished_) return;  // closed while the read was out (idle, or a failed flush)
      if (flushing_) {        // the flush hands the read on when it is done
        parked_ = true;
        parked_ok_ = ok;
        return;
      }
    }
    HandleRead(ok);
  }

  void OnDone() override {
    TakeBackFromGrpc(this);
    // After Remove returns no tick runs or will run.
    if (tick_id_ != 0) service_->ticker_.Remove(tick_id_);
    GiveSlotBack();
    delete this;
  }

 private:
  // A message read (ok) or the end of the client's stream (or a cancel: then Finish is
  // ignored). Owns the chain.
  void HandleRead(bool ok) {
    if (!ok) {
      FinishWith(Flush());
      return;
    }
    int64_t index = summary_.received();
    summary_.set_received(index + 1);
    if (!grpc::SerializationTraits<v1::SubmitCropsRequest>::Deserialize(&message_, &crop_).ok()) {
      Status flushed = Flush();
      FinishWith(!flushed.ok()
                     ? flushed
                     : Status::InvalidArgument(
                           "crops[" + std::to_string(index) +
                           "]: not a visa.v1.SubmitCropsRequest message; the stream ends here (" +
                           std::to_string(summary_.accepted()) + " crops before it were queued)"));
      return;
    }
    // The image check decodes the image: on the pool, then the rest goes on from there (the
    // next read starts once this crop is checked, so a stream has one crop in the pool).
    service_->image_checks_->Run(
        [this, index] { Checked(index, CheckSubmittedCrop(crop_, service_->limits_)); });
  }

  // On an image-check thread: queue the crop (or reject it), then read on. The crops held
  // (batch_) never exceed limits.max_stream_buffer_bytes: they are queued first when this one
  // would not fit (a crop alone always fits: the limit >= max_image_bytes).
  void Checked(int64_t index, StatusOr<CropRecord> rec) {
    const auto cap = static_cast<size_t>(service_->limits_.max_stream_buffer_bytes);
    Status flushed;
    if (!rec.ok()) {
      Reject(index, crop_.record().audit_key(), rec.status().message());
    } else if (crop_.replace() && !may_replace_) {
      Reject(index, crop_.record().audit_key(),
             "replace: needs the admin role (it discards the audit of the stored image); submit "
             "it without replace, or with an admin token");
    } else {
      // One Enqueue call takes one replace flag: a crop that asks otherwise starts a new batch.
      if (batch_bytes_ + crop_.image().size() > cap ||
          (!batch_.empty() && crop_.replace() != batch_replace_)) {
        flushed = Flush();
      }
      batch_replace_ = crop_.replace();
      batch_bytes_ += crop_.image().size();
      batch_.push_back(storage::CropToEnqueue{std::move(*rec), std::move(*crop_.mutable_image())});
      batch_index_.push_back(index);
    }
    crop_.Clear();
    const size_t full = flushes_ == 0 ? kFirstSubmitBatchCrops : kSubmitBatchCrops;
    if (flushed.ok() && (batch_.size() >= full || batch_bytes_ >= cap)) {
      flushed = Flush();
    }
    if (!flushed.ok()) {
      FinishWith(flushed);
      return;
    }
    ReadNext();
  }

  // On the ticker's thread: nothing slow here (a flush goes to the pool).
  void Tick(Clock::time_point now) VISA_EXCLUDES(mu_) {
    MutexLock lock(&mu_);
    if (finished_ || !reading_ || flushing_) return;
    const bool idle = now - read_started_ >= idle_timeout_;
    if (!idle && !(holding_ && now - read_started_ >= kSubmitLinger)) return;
    flushing_ = true;
    timed_out_ = idle;
    holding_ = false;
    service_->image_checks_->Run([this] { FlushWhileReading(); });
  }

  // On the pool, while the stream waits for its client: queues what the stream holds, then
  // closes an idle stream, or hands on a read that completed meanwhile.
  void FlushWhileReading() VISA_EXCLUDES(mu_) {
    Status flushed = Flush();
    bool parked = false, parked_ok = false, timed_out = false;
    {
      MutexLock lock(&mu_);
      flushing_ = false;
      parked = parked_;
      parked_ok = parked_ok_;
      parked_ = false;
      timed_out = timed_out_;
      if (flushed.ok() && !timed_out && !parked) return;  // still waiting for the client
    }
    if (!flushed.ok()) {
      FinishWith(flushed);
    } else if (timed_out) {
      FinishWith(Status::DeadlineExceeded(
          "SubmitCrops: no message for " + std::to_string(service_->limits_.submit_idle_timeout_s) +
          " s (limits.submit_idle_timeout_s), the stream is closed: of the " +
          std::to_string(summary_.received()) + " crops it sent, " +
          std::to_string(summary_.accepted()) + " are queued, " +
          std::to_string(summary_.already_known()) + " were known already and " +
          std::to_string(summary_.rejected()) +
          " rejected; send the rest on a new stream, and end a stream when there is nothing "
          "more to send"));
    } else {
      HandleRead(parked_ok);
    }
  }

  // Every hand-over to gRPC goes through these two (grpc_handoff.h).
  void ReadNext() VISA_EXCLUDES(mu_) {
    {
      MutexLock lock(&mu_);
      reading_ = true;
      read_started_ = Clock::now();
      holding_ = !batch_.empty();
    }
    HandOffToGrpc(this);
    StartRead(&message_);
  }
  void FinishWith(const Status& s) VISA_EXCLUDES(mu_) {
    {
      MutexLock lock(&mu_);
      if (finished_) return;
      finished_ = true;
    }
    // The slot is free before the client hears the end, so that a client opening its next
    // stream at once (its share may be one) is not refused by a slot this one still holds.
    GiveSlotBack();
    if (s.ok()) {
      bool own = false;
      if (!grpc::SerializationTraits<v1::SubmitCropsResponse>::Serialize(summary_, response_, &own)
               .ok()) {
        HandOffToGrpc(this);
        Finish(grpc::Status(grpc::StatusCode::INTERNAL, "SubmitCrops: summary not serialized"));
        return;
      }
    }
    HandOffToGrpc(this);
    Finish(ToGrpcStatus(s));
  }

  void GiveSlotBack() {
    if (counted_.exchange(false)) service_->submit_slots_.Give(caller_, may_replace_);
  }

  void Reject(int64_t index, const std::string& key, const std::string& reason) {
    summary_.set_rejected(summary_.rejected() + 1);
    if (summary_.rejections_size() >= kMaxListedRejections) return;
    v1::Rejection* r = summary_.add_rejections();
    r->set_index(index);
    r->set_audit_key(key.substr(0, kMaxAuditKeyLength));
    r->set_reason(reason);
  }

  Status Flush() {
    if (batch_.empty()) return Status::Ok();
    StatusOr<std::vector<storage::EnqueueResult>> res =
        service_->bank_->Enqueue(batch_, batch_replace_);
    if (!res.ok()) return res.status().WithContext("enqueue");
    int64_t accepted = 0;
    for (size_t i = 0; i < res->size(); ++i) {
      const storage::EnqueueResult& r = (*res)[i];
      switch (r.outcome) {
        case storage::EnqueueOutcome::kAccepted:
          ++accepted;
          break;
        case storage::EnqueueOutcome::kReplaced:
          ++accepted;
          summary_.set_replaced(summary_.replaced() + 1);
          break;
        case storage::EnqueueOutcome::kAlreadyKnown:
          summary_.set_already_known(summary_.already_known() + 1);
          break;
        case storage::EnqueueOutcome::kRejected:
          Reject(batch_index_[i], batch_[i].crop.audit_key,
                 WithSubmitAdvice(r.status, InStreamTerms(r.status.message(), i, batch_index_[i])));
          break;
      }
    }
    summary_.set_accepted(summary_.accepted() + accepted);
    if (accepted > 0 && service_->work_ != nullptr) service_->work_->Wake();
    batch_.clear();
    batch_index_.clear();
    batch_bytes_ = 0;
    ++flushes_;
    return Status::Ok();
  }

  // The bank names a crop by its place in the batch ("crops[2].jpeg: ..."); the caller knows it
  // by its place in the stream (the rejection's index): say that one.
  static std::string InStreamTerms(const std::string& reason, size_t in_batch, int64_t in_stream) {
    const std::string batch_name = "crops[" + std::to_string(in_batch) + "]";
    if (reason.rfind(batch_name, 0) != 0) return reason;
    return "crops[" + std::to_string(in_stream) + "]" + reason.substr(batch_name.size());
  }

  // A key stored with another image (ALREADY_EXISTS): the bank's advice names its own API; say
  // what a SubmitCrops caller does instead.
  static std::string WithSubmitAdvice(const Status& status, std::string reason) {
    if (status.code() != StatusCode::kAlreadyExists) return reason;
    const size_t advice = reason.rfind(" (");
    if (advice != std::string::npos) reason.resize(advice);
    return reason +
           " (submit it again with replace set, with an admin token, to audit the new image)";
  }

  AuditServiceImpl* const service_;
  grpc::ByteBuffer* const response_;
  const std::chrono::seconds idle_timeout_;
  int caller_ = TokenTable::kAnonymousCaller;
  // Holds a slot of service_->submit_slots_, given back by the first of FinishWith and OnDone.
  std::atomic<bool> counted_{false};
  bool may_replace_ = false;  // the caller is an admin
  uint64_t tick_id_ = 0;      // registered with service_->ticker_ (0: never)

  // The chain's own state: one thread at a time (the chain, or a flush while a read is out).
  bool batch_replace_ = false;  // the replace flag of every crop in batch_
  v1::SubmitCropsResponse summary_;
  grpc::ByteBuffer message_;
  v1::SubmitCropsRequest crop_;
  std::vector<storage::CropToEnqueue> batch_;
  std::vector<int64_t> batch_index_;
  size_t batch_bytes_ = 0;
  int64_t flushes_ = 0;  // batches queued so far

  // What the ticks, the reads and the flushes share.
  Mutex mu_;
  bool reading_ VISA_GUARDED_BY(mu_) = false;  // a StartRead is out
  Clock::time_point read_started_ VISA_GUARDED_BY(mu_);
  bool holding_ VISA_GUARDED_BY(mu_) = false;    // batch_ held crops when the read started
  bool flushing_ VISA_GUARDED_BY(mu_) = false;   // FlushWhileReading owns the batch
  bool timed_out_ VISA_GUARDED_BY(mu_) = false;  // that flush closes the stream
  bool parked_ VISA_GUARDED_BY(mu_) = false;     // a read completed during that flush
  bool parked_ok_ VISA_GUARDED_BY(mu_) = false;
  bool finished_ VISA_GUARDED_BY(mu_) = false;  // Finish called (or about to be)
};

grpc::ServerReadReactor<grpc::ByteBuffer>* NewSubmitReactor(AuditServiceImpl* service,
                                                            grpc::CallbackServerContext* ctx,
                                                            grpc::ByteBuffer* response) {
  return new SubmitReactor(service, ctx, response);
}

}  // namespace visa::server

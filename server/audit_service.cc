#include "server/audit_service.h"

#include <algorithm>
#include <map>

#include "core/mutex.h"
#include "proto_convert/audit_view.h"
#include "proto_convert/proto_convert.h"
#include "proto_convert/stats_convert.h"
#include "server/crop_intake.h"
#include "server/grpc_edge.h"
#include "server/grpc_handoff.h"
#include "server/log.h"
#include "server/stream_reactors.h"

namespace visa::server {
namespace {

using grpc::CallbackServerContext;
using Clock = std::chrono::steady_clock;

constexpr size_t kSubmitBatchCrops = 64;
// A stream's first batch is queued at this size: an idle server starts auditing while the rest
// of the batch arrives (64 crops checked one after another took some 10 ms).
constexpr size_t kFirstSubmitBatchCrops = 4;
constexpr int kMaxListedRejections = 1000;
constexpr int kDefaultPageSize = 256;

// Finishes a unary call with the error of `expr`, if any.
#define VISA_RETURN_IF_ERROR_TO(ctx, expr)                         \
  do {                                                             \
    ::visa::Status visa_status_ = (expr);                          \
    if (!visa_status_.ok()) return FinishUnary(ctx, visa_status_); \
  } while (0)

// Auth and deadline checks every unary handler starts with.
Status Admit(const CallbackServerContext& ctx, const TokenTable& tokens, std::string_view rpc) {
  return AdmitCall(ctx, tokens, RequiredRole(rpc), rpc);
}

}  // namespace

Role RequiredRole(std::string_view method) {
  if (method == "SubmitCrops") return Role::kWriter;
  if (method == "Pause" || method == "Resume" || method == "RetryFailed") return Role::kAdmin;
  return Role::kReader;
}

// ---- SubmitCrops: reads crops, checks each, enqueues them in batches. Raw: each message is
// parsed here, so that one that is no visa.v1.SubmitCropsRequest ends the stream with
// INVALID_ARGUMENT (gRPC's own parse failure looks like the end of the stream).
class SubmitReactor final : public grpc::ServerReadReactor<grpc::ByteBuffer> {
 public:
  SubmitReactor(AuditServiceImpl* service, CallbackServerContext* ctx, grpc::ByteBuffer* response)
      : service_(service), response_(response) {
    Status s = AuthorizeCall(*ctx, *service->tokens_, Role::kWriter);
    if (s.ok()) {
      // Replacing a stored image discards its audit: an admin's call only (per crop).
      may_replace_ = AuthorizeCall(*ctx, *service->tokens_, Role::kAdmin).ok();
      counted_ = true;
      const int64_t open = service->submit_streams_.fetch_add(1) + 1;
      if (open > service->limits_.max_submit_streams) {
        s = Status::ResourceExhausted(
            "SubmitCrops: " + std::to_string(service->limits_.max_submit_streams) +
            " streams are open already (limits.max_submit_streams); retry when one has finished");
      }
    }
    if (!s.ok()) {
      FinishWith(s);
      return;
    }
    ReadNext();
  }

  void OnReadDone(bool ok) override {
    TakeBackFromGrpc(this);
    if (!ok) {  // end of the client's stream (or cancelled: then Finish is ignored)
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

  void OnDone() override {
    TakeBackFromGrpc(this);
    if (counted_) service_->submit_streams_.fetch_sub(1);
    delete this;
  }

 private:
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

  // Every hand-over to gRPC goes through these two (grpc_handoff.h).
  void ReadNext() {
    HandOffToGrpc(this);
    StartRead(&message_);
  }
  void FinishWith(const Status& s) {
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
  bool counted_ = false;        // counted in service_->submit_streams_
  bool may_replace_ = false;    // the caller is an admin
  bool batch_replace_ = false;  // the replace flag of every crop in batch_
  v1::SubmitCropsResponse summary_;
  grpc::ByteBuffer message_;
  v1::SubmitCropsRequest crop_;
  std::vector<storage::CropToEnqueue> batch_;
  std::vector<int64_t> batch_index_;
  size_t batch_bytes_ = 0;
  int64_t flushes_ = 0;  // batches queued so far
};

// ---- ListAudits: one bank page per streamed message.
class ListReactor final : public grpc::ServerWriteReactor<v1::ListAuditsResponse> {
 public:
  ListReactor(AuditServiceImpl* service, CallbackServerContext* ctx, storage::ListFilter filter,
              std::string token, int page_size, int64_t limit, v1::AuditView view)
      : service_(service),
        ctx_(ctx),
        filter_(std::move(filter)),
        token_(std::move(token)),
        page_size_(page_size),
        remaining_(limit),
        view_(view) {
    MutexLock lock(&mu_);
    NextLocked();
  }
  void OnWriteDone(bool ok) override VISA_EXCLUDES(mu_) {
    TakeBackFromGrpc(this);
    MutexLock lock(&mu_);
    if (!ok) {
      FinishLocked(grpc::Status(grpc::StatusCode::CANCELLED, "write failed"));
      return;
    }
    if (last_) {
      FinishLocked(grpc::Status::OK);
      return;
    }
    NextLocked();
  }
  void OnCancel() override VISA_EXCLUDES(mu_) {
    TakeBackFromGrpc(this);
    MutexLock lock(&mu_);
    FinishLocked(grpc::Status(grpc::StatusCode::CANCELLED, "cancelled"));
  }
  void OnDone() override {
    TakeBackFromGrpc(this);
    delete this;
  }

 private:
  void NextLocked() VISA_REQUIRES(mu_) {
    if (finished_) return;
    if (DeadlinePassed(*ctx_)) {
      FinishLocked(grpc::Status(grpc::StatusCode::DEADLINE_EXCEEDED, "ListAudits: deadline"));
      return;
    }
    int n = page_size_;
    if (remaining_ > 0 && remaining_ < n) n = static_cast<int>(remaining_);
    StatusOr<storage::ListPage> page = service_->bank_->List(filter_, token_, n);
    if (!page.ok()) {
      FinishLocked(ToGrpcStatus(page.status()));
      return;
    }
    page_.Clear();
    for (AuditRecord& r : page->records) {
      v1::AuditRecord* out = page_.add_records();
      proto_convert::ToProto(std::move(r), out);
      if (view_ == v1::AUDIT_VIEW_TRAINING) *out = proto_convert::InView(*out, view_);
    }
    for (const storage::UnreadableRecord& u : page->unreadable) {
      v1::UnreadableAudit* out = page_.add_unreadable();
      out->set_audit_key(u.audit_key);
      out->set_error(u.status.message());
    }
    token_ = page->next_page_token;
    if (remaining_ > 0) {
      remaining_ -= static_cast<int64_t>(page->records.size());
      if (remaining_ <= 0) last_ = true;
    }
    if (token_.empty()) last_ = true;
    page_.set_next_page_token(token_);
    HandOffToGrpc(this);
    StartWrite(&page_);
  }
  void FinishLocked(const grpc::Status& s) VISA_REQUIRES(mu_) {
    if (finished_) return;
    finished_ = true;
    HandOffToGrpc(this);
    Finish(s);
  }

  AuditServiceImpl* const service_;
  CallbackServerContext* const ctx_;
  const storage::ListFilter filter_;
  Mutex mu_;
  std::string token_ VISA_GUARDED_BY(mu_);
  const int page_size_;
  int64_t remaining_ VISA_GUARDED_BY(mu_);  // 0 = no limit
  const v1::AuditView view_;
  v1::ListAuditsResponse page_ VISA_GUARDED_BY(mu_);
  bool last_ VISA_GUARDED_BY(mu_) = false;
  bool finished_ VISA_GUARDED_BY(mu_) = false;
};

AuditServiceImpl::AuditServiceImpl(storage::Bank* bank, const TokenTable* tokens, Limits limits,
                                   WorkControl* work, int64_t cache_bytes)
    : bank_(bank),
      tokens_(tokens),
      limits_(limits),
      work_(work),
      cache_(std::make_unique<AuditRecordCache>(bank, cache_bytes)),
      image_checks_(std::make_unique<TaskPool>(static_cast<int>(limits.image_check_threads))) {}

AuditServiceImpl::~AuditServiceImpl() = default;

bool AuditServiceImpl::bank_writes_ok() const {
  return !draining_ && !bank_->read_only() && (work_ == nullptr || work_->storage_error().empty());
}

Status AuditServiceImpl::FillProgress(v1::Progress* p) const {
  StatusOr<storage::StateCounts> c = bank_->CountsByState();
  if (!c.ok()) return c.status();
  p->Clear();
  p->set_pending(c->pending);
  p->set_leased(c->leased);
  p->set_done(c->done);
  p->set_failed(c->failed);
  p->set_total(c->total() - c->held);
  p->set_held(c->held);
  p->set_eta_s(-1);
  if (work_ != nullptr) work_->FillProgress(c->pending + c->leased, p);
  p->set_draining(p->draining() || draining_);
  return Status::Ok();
}

grpc::ServerReadReactor<grpc::ByteBuffer>* AuditServiceImpl::SubmitCrops(
    CallbackServerContext* ctx, grpc::ByteBuffer* summary) {
  return new SubmitReactor(this, ctx, summary);
}

grpc::ServerUnaryReactor* AuditServiceImpl::GetProgress(CallbackServerContext* ctx,
                                                        const v1::GetProgressRequest*,
                                                        v1::GetProgressResponse* resp) {
  VISA_RETURN_IF_ERROR_TO(ctx, Admit(*ctx, *tokens_, "GetProgress"));
  return FinishUnary(ctx, FillProgress(resp->mutable_progress()));
}

grpc::ServerWriteReactor<v1::WatchProgressResponse>* AuditServiceImpl::WatchProgress(
    CallbackServerContext* ctx, const v1::WatchProgressRequest* req) {
  Status s = AuthorizeCall(*ctx, *tokens_, Role::kReader);
  if (s.ok() && req->interval_ms() != 0 && req->interval_ms() < 100) {
    s = Status::InvalidArgument("interval_ms: at least 100 (or 0 for 1000)");
  }
  if (!s.ok()) return new FinishedWriter<v1::WatchProgressResponse>(s);
  auto interval = std::chrono::milliseconds(req->interval_ms() == 0 ? 1000 : req->interval_ms());
  return new WatchWriter<v1::WatchProgressResponse>(
      &ticker_, interval, [this](v1::WatchProgressResponse* p, bool* send) {
        *send = true;
        return FillProgress(p->mutable_progress());
      });
}

grpc::ServerUnaryReactor* AuditServiceImpl::GetAudit(CallbackServerContext* ctx,
                                                     const v1::GetAuditRequest* req,
                                                     v1::GetAuditResponse* resp) {
  VISA_RETURN_IF_ERROR_TO(ctx, Admit(*ctx, *tokens_, "GetAudit"));
  VISA_RETURN_IF_ERROR_TO(ctx, ValidateAuditKey(req->audit_key(), "audit_key"));
  VISA_RETURN_IF_ERROR_TO(ctx, proto_convert::CheckView(req->view(), "view"));
  StatusOr<AuditRecord> r = bank_->GetAudit(req->audit_key());
  if (!r.ok()) return FinishUnary(ctx, r.status());
  v1::AuditRecord* out = resp->mutable_record();
  proto_convert::ToProto(std::move(*r), out);
  if (req->view() == v1::AUDIT_VIEW_TRAINING) *out = proto_convert::InView(*out, req->view());
  if (req->include_views()) {
    size_t chosen = 0;
    StatusOr<std::vector<AuditRecord>> views = bank_->AuditsOfInstance(req->audit_key(), &chosen);
    if (!views.ok()) return FinishUnary(ctx, views.status());
    for (AuditRecord& v : *views) {
      v1::AuditRecord* p = resp->add_views();
      proto_convert::ToProto(std::move(v), p);
      if (req->view() == v1::AUDIT_VIEW_TRAINING) *p = proto_convert::InView(*p, req->view());
    }
    resp->set_chosen_view_index(static_cast<int32_t>(chosen));
  }
  return FinishUnary(ctx, Status::Ok());
}

// Raw on both sides: the request is parsed here, and the response is the cache's serialized
// BatchGetAuditsResponse, handed to gRPC without being parsed or copied again.
grpc::ServerUnaryReactor* AuditServiceImpl::BatchGetAudits(CallbackServerContext* ctx,
                                                           const grpc::ByteBuffer* request,
                                                           grpc::ByteBuffer* response) {
  VISA_RETURN_IF_ERROR_TO(ctx, Admit(*ctx, *tokens_, "BatchGetAudits"));
  v1::BatchGetAuditsRequest req;
  grpc::ByteBuffer copy(*request);  // Deserialize consumes its buffer (the slices are shared)
  if (!grpc::SerializationTraits<v1::BatchGetAuditsRequest>::Deserialize(&copy, &req).ok()) {
    return FinishUnary(ctx,
                       Status::InvalidArgument("request: not a visa.v1.BatchGetAuditsRequest"));
  }
  if (req.audit_keys_size() > limits_.max_batch_keys) {
    return FinishUnary(
        ctx, Status::InvalidArgument("audit_keys: " + std::to_string(req.audit_keys_size()) +
                                     " keys, at most " + std::to_string(limits_.max_batch_keys)));
  }
  std::vector<std::string> keys;
  keys.reserve(req.audit_keys_size());
  for (int i = 0; i < req.audit_keys_size(); ++i) {
    VISA_RETURN_IF_ERROR_TO(
        ctx, ValidateAuditKey(req.audit_keys(i), "audit_keys[" + std::to_string(i) + "]"));
    keys.push_back(std::move(*req.mutable_audit_keys(i)));
  }
  VISA_RETURN_IF_ERROR_TO(ctx, proto_convert::CheckView(req.view(), "view"));
  StatusOr<std::string> wire = cache_->BatchGetResponse(keys, req.view());
  if (!wire.ok()) return FinishUnary(ctx, wire.status());
  if (static_cast<int64_t>(wire->size()) > limits_.max_message_bytes) {
    return FinishUnary(ctx, Status::ResourceExhausted(
                                "response: " + std::to_string(wire->size()) + " bytes, over " +
                                "limits.max_message_bytes; ask for fewer keys per call"));
  }
  auto* owned = new std::string(std::move(wire).value());
  grpc::Slice slice(
      owned->data(), owned->size(), [](void* p) { delete static_cast<std::string*>(p); }, owned);
  *response = grpc::ByteBuffer(&slice, 1);
  return FinishUnary(ctx, Status::Ok());
}

grpc::ServerWriteReactor<v1::ListAuditsResponse>* AuditServiceImpl::ListAudits(
    CallbackServerContext* ctx, const v1::ListAuditsRequest* req) {
  auto fail = [](const Status& s) { return new FinishedWriter<v1::ListAuditsResponse>(s); };
  if (Status s = AuthorizeCall(*ctx, *tokens_, Role::kReader); !s.ok()) return fail(s);
  if (req->page_size() < 0 || req->page_size() > limits_.max_page_size) {
    return fail(
        Status::InvalidArgument("page_size: must be 0..." + std::to_string(limits_.max_page_size)));
  }
  if (req->limit() < 0) return fail(Status::InvalidArgument("limit: must be >= 0"));
  storage::ListFilter f;
  if (!req->scene_token().empty()) {
    if (Status s = ValidateAuditKey(req->scene_token(), "scene_token"); !s.ok()) return fail(s);
    f.scene_token = req->scene_token();
  }
  if (!req->sample_token().empty()) {
    if (Status s = ValidateAuditKey(req->sample_token(), "sample_token"); !s.ok()) return fail(s);
    f.sample_token = req->sample_token();
  }
  if (req->has_status()) {
    f.status = proto_convert::FromProto(req->status());
    if (!f.status) return fail(Status::InvalidArgument("status: unknown value"));
  }
  if (req->has_object_class()) {
    f.audited_class = proto_convert::FromProto(req->object_class());
    if (!f.audited_class) return fail(Status::InvalidArgument("object_class: unknown value"));
  }
  if (req->has_annotation_class()) {
    f.annotation_class = proto_convert::FromProto(req->annotation_class());
    if (!f.annotation_class) {
      return fail(Status::InvalidArgument("annotation_class: unknown value"));
    }
  }
  if (req->page_token().size() > 4096) {
    return fail(Status::InvalidArgument("page_token: too long to be a page token"));
  }
  int page_size = req->page_size() == 0 ? std::min<int>(kDefaultPageSize, limits_.max_page_size)
                                        : req->page_size();
  if (Status s = proto_convert::CheckView(req->view(), "view"); !s.ok()) return fail(s);
  return new ListReactor(this, ctx, std::move(f), req->page_token(), page_size, req->limit(),
                         req->view());
}

grpc::ServerUnaryReactor* AuditServiceImpl::GetStats(CallbackServerContext* ctx,
                                                     const v1::GetStatsRequest*,
                                                     v1::GetStatsResponse* resp) {
  VISA_RETURN_IF_ERROR_TO(ctx, Admit(*ctx, *tokens_, "GetStats"));
  StatusOr<BankStats> s = bank_->Stats();
  if (!s.ok()) return FinishUnary(ctx, s.status());
  proto_convert::ToProto(*s, resp);
  return FinishUnary(ctx, Status::Ok());
}

grpc::ServerUnaryReactor* AuditServiceImpl::Pause(CallbackServerContext* ctx,
                                                  const v1::PauseRequest*,
                                                  v1::PauseResponse* resp) {
  VISA_RETURN_IF_ERROR_TO(ctx, Admit(*ctx, *tokens_, "Pause"));
  if (work_ == nullptr) {
    return FinishUnary(ctx, Status::FailedPrecondition("Pause: this server runs no workers"));
  }
  work_->SetPaused(true);
  Log(LogLevel::kInfo, "admin.pause");
  resp->set_paused(work_->paused());
  return FinishUnary(ctx, Status::Ok());
}

grpc::ServerUnaryReactor* AuditServiceImpl::Resume(CallbackServerContext* ctx,
                                                   const v1::ResumeRequest*,
                                                   v1::ResumeResponse* resp) {
  VISA_RETURN_IF_ERROR_TO(ctx, Admit(*ctx, *tokens_, "Resume"));
  if (work_ == nullptr) {
    return FinishUnary(ctx, Status::FailedPrecondition("Resume: this server runs no workers"));
  }
  work_->SetPaused(false);
  Log(LogLevel::kInfo, "admin.resume");
  resp->set_paused(work_->paused());
  return FinishUnary(ctx, Status::Ok());
}

grpc::ServerUnaryReactor* AuditServiceImpl::RetryFailed(CallbackServerContext* ctx,
                                                        const v1::RetryFailedRequest*,
                                                        v1::RetryFailedResponse* resp) {
  VISA_RETURN_IF_ERROR_TO(ctx, Admit(*ctx, *tokens_, "RetryFailed"));
  StatusOr<int64_t> n = bank_->RetryFailed();
  if (!n.ok()) return FinishUnary(ctx, n.status());
  resp->set_requeued(*n);
  Log(LogLevel::kInfo, "admin.retry_failed", {{"requeued", std::to_string(*n)}});
  if (*n > 0 && work_ != nullptr) work_->Wake();
  return FinishUnary(ctx, Status::Ok());
}

}  // namespace visa::server

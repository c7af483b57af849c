#include "server/audit_service.h"

#include <algorithm>
#include <map>

#include "audit/log.h"
#include "core/mutex.h"
#include "proto_convert/audit_view.h"
#include "proto_convert/progress_convert.h"
#include "proto_convert/proto_convert.h"
#include "proto_convert/stats_convert.h"
#include "server/crop_intake.h"
#include "server/grpc_edge.h"
#include "server/grpc_handoff.h"
#include "server/stream_reactors.h"
#include "server/submit_reactor.h"

namespace visa::server {
namespace {

using grpc::CallbackServerContext;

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

AuditServiceImpl::AuditServiceImpl(storage::Bank* bank, const TokenTable* tokens,
                                   audit::Limits limits, audit::WorkControl* work,
                                   int64_t cache_bytes)
    : bank_(bank),
      tokens_(tokens),
      limits_(limits),
      work_(work),
      submit_slots_({"SubmitCrops", "streams", limits.max_submit_streams,
                     "limits.max_submit_streams",
                     std::min(limits.max_submit_streams_per_token, limits.max_submit_streams),
                     "limits.max_submit_streams_per_token", "finish one of them first",
                     "retry when one has finished"}),
      watch_slots_({"WatchProgress", "watching streams", 0, "", limits.max_watchers_per_token,
                    "limits.max_watchers_per_token",
                    "cancel one of them (one watcher per client is enough), or poll GetProgress",
                    ""}),
      cache_(std::make_unique<AuditRecordCache>(bank, cache_bytes)),
      board_(std::make_unique<ProgressBoard>([this](v1::Progress* p) { return FillProgress(p); })),
      image_checks_(
          std::make_unique<audit::TaskPool>(static_cast<int>(limits.image_check_threads))) {}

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
  if (work_ != nullptr) proto_convert::ToProto(work_->Progress(c->pending + c->leased), p);
  p->set_draining(p->draining() || draining_);
  return Status::Ok();
}

grpc::ServerReadReactor<grpc::ByteBuffer>* AuditServiceImpl::SubmitCrops(
    CallbackServerContext* ctx, grpc::ByteBuffer* summary) {
  return NewSubmitReactor(this, ctx, summary);
}

grpc::ServerUnaryReactor* AuditServiceImpl::GetProgress(CallbackServerContext* ctx,
                                                        const v1::GetProgressRequest*,
                                                        v1::GetProgressResponse* resp) {
  VISA_RETURN_IF_ERROR_TO(ctx, Admit(*ctx, *tokens_, "GetProgress"));
  return FinishUnary(ctx, FillProgress(resp->mutable_progress()));
}

grpc::ServerWriteReactor<v1::WatchProgressResponse>* AuditServiceImpl::WatchProgress(
    CallbackServerContext* ctx, const v1::WatchProgressRequest* req) {
  int caller = TokenTable::kAnonymousCaller;
  Status s = AuthorizeCall(*ctx, *tokens_, Role::kReader, &caller);
  if (s.ok() && req->interval_ms() != 0 && req->interval_ms() < 100) {
    s = Status::InvalidArgument("interval_ms: at least 100 (or 0 for 1000)");
  }
  if (s.ok()) s = watch_slots_.Take(caller, /*admin=*/false);
  if (!s.ok()) return new FinishedWriter<v1::WatchProgressResponse>(s);
  auto interval = std::chrono::milliseconds(req->interval_ms() == 0 ? 1000 : req->interval_ms());
  // The figures come from the board: a tick copies them, it never queries.
  const uint64_t since = board_->Subscribe(interval);
  return new WatchWriter<v1::WatchProgressResponse>(
      &ticker_, interval,
      [this, since](v1::WatchProgressResponse* p, bool* send) {
        Status figures;
        *send = board_->Latest(since, &figures, p->mutable_progress());
        return figures;
      },
      [this, caller, interval] {
        board_->Unsubscribe(interval);
        watch_slots_.Give(caller, /*admin=*/false);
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
  audit::Log(audit::LogLevel::kInfo, "admin.pause");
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
  audit::Log(audit::LogLevel::kInfo, "admin.resume");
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
  audit::Log(audit::LogLevel::kInfo, "admin.retry_failed", {{"requeued", std::to_string(*n)}});
  if (*n > 0 && work_ != nullptr) work_->Wake();
  return FinishUnary(ctx, Status::Ok());
}

}  // namespace visa::server

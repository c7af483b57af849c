// The visa.v1.AuditService handlers (and, in health_service.h, grpc.health.v1.Health's), on
// gRPC's callback API: no thread per call; unary calls run their (short) bank read on gRPC's
// callback threads, the streams are reactors (the generic ones in stream_reactors.h), and the
// watching streams are driven by one shared Ticker; WatchProgress's figures come from one
// ProgressBoard (server/progress_board.h: one count query per tick for all watchers, on its
// own thread), and a token holds at most limits.max_watchers_per_token watchers. SubmitCrops
// (server/submit_reactor.h) checks each image (a decode) on a pool of its own
// (limits.image_check_threads), so costly images never hold the threads the queries run on; its
// streams take slots per token (server/stream_slots.h: limits.max_submit_streams,
// limits.max_submit_streams_per_token).
//
//   AuditServiceImpl service(bank, &tokens, config.limits, worker /*audit::WorkControl*, or
//   nullptr*/,
//                            config.cache_mb << 20 /*BatchGetAudits' cache; 0 = none*/);
//   HealthServiceImpl health(&service);
//   builder.RegisterService(&service); builder.RegisterService(&health);
// (AuditServer::Start, server/audit_server.h, does this; `visa serve` goes through it.)
//
// Every RPC first checks the caller's token for its role (server/auth.h), except
// grpc.health.v1.Health's Check and Watch: they answer without a token (a Kubernetes grpc
// readiness probe sends no headers) and say only SERVING, NOT_SERVING or unknown. Bad input is
// INVALID_ARGUMENT naming the field; an absent audit is NOT_FOUND. Bank errors pass through
// with their own codes (UNAVAILABLE when the bank is busy: the client may retry).
//
// Ownership: borrows the bank, the tokens and the work control; they must outlive the gRPC
// server. Thread safety: all handlers may run concurrently.
#ifndef VISA_SERVER_AUDIT_SERVICE_H_
#define VISA_SERVER_AUDIT_SERVICE_H_

#include <atomic>
#include <memory>

#include <grpcpp/support/byte_buffer.h>

#include "audit/limits.h"
#include "audit/task_pool.h"
#include "audit/work_control.h"
#include "server/audit_record_cache.h"
#include "server/auth.h"
#include "server/health_service.h"
#include "server/progress_board.h"
#include "server/stream_slots.h"
#include "server/ticker.h"
#include "storage/bank.h"
#include "visa/v1/audit_service.grpc.pb.h"

namespace visa::server {

// The role each RPC needs (docs/service.md's table).
Role RequiredRole(std::string_view method);  // e.g. "SubmitCrops" -> kWriter

// BatchGetAudits is a raw method (its request parsed in the handler, its response the
// serialized bytes of AuditRecordCache), and so is SubmitCrops (each crop parsed in the handler,
// so that a message that is no Crop ends the stream with INVALID_ARGUMENT); the wire format is
// visa.v1's as for every other RPC.
class AuditServiceImpl final : public v1::AuditService::WithRawCallbackMethod_SubmitCrops<
                                   v1::AuditService::WithRawCallbackMethod_BatchGetAudits<
                                       v1::AuditService::CallbackService>> {
 public:
  // cache_bytes: the most record bytes BatchGetAudits keeps in memory (0 = none; see
  // server/audit_record_cache.h).
  AuditServiceImpl(storage::Bank* bank, const TokenTable* tokens, audit::Limits limits,
                   audit::WorkControl* work, int64_t cache_bytes = 0);
  ~AuditServiceImpl() override;

  // Once set, health reports NOT_SERVING and progress reports draining.
  void SetDraining() { draining_ = true; }
  bool draining() const { return draining_; }
  // Whether the bank takes the server's writes: not read-only, not draining, and the workers
  // meet no storage fault (health service kBankWritesHealthName).
  bool bank_writes_ok() const;

  // Fills the counts from the bank and the live figures from the workers (one count query).
  Status FillProgress(v1::Progress* p) const;
  // How many count queries WatchProgress's board has run (one per tick for all watchers).
  int64_t progress_queries() const { return board_->computations(); }

  const TokenTable& tokens() const { return *tokens_; }
  const audit::WorkControl* work() const { return work_; }  // nullptr without workers
  Ticker& ticker() { return ticker_; }

  grpc::ServerReadReactor<grpc::ByteBuffer>* SubmitCrops(grpc::CallbackServerContext* ctx,
                                                         grpc::ByteBuffer* summary) override;
  grpc::ServerUnaryReactor* GetProgress(grpc::CallbackServerContext* ctx,
                                        const v1::GetProgressRequest* req,
                                        v1::GetProgressResponse* resp) override;
  grpc::ServerWriteReactor<v1::WatchProgressResponse>* WatchProgress(
      grpc::CallbackServerContext* ctx, const v1::WatchProgressRequest* req) override;
  grpc::ServerUnaryReactor* GetAudit(grpc::CallbackServerContext* ctx,
                                     const v1::GetAuditRequest* req,
                                     v1::GetAuditResponse* resp) override;
  grpc::ServerUnaryReactor* BatchGetAudits(grpc::CallbackServerContext* ctx,
                                           const grpc::ByteBuffer* request,
                                           grpc::ByteBuffer* response) override;
  grpc::ServerWriteReactor<v1::ListAuditsResponse>* ListAudits(
      grpc::CallbackServerContext* ctx, const v1::ListAuditsRequest* req) override;
  grpc::ServerUnaryReactor* GetStats(grpc::CallbackServerContext* ctx,
                                     const v1::GetStatsRequest* req,
                                     v1::GetStatsResponse* resp) override;
  grpc::ServerUnaryReactor* Pause(grpc::CallbackServerContext* ctx, const v1::PauseRequest* req,
                                  v1::PauseResponse* resp) override;
  grpc::ServerUnaryReactor* Resume(grpc::CallbackServerContext* ctx, const v1::ResumeRequest* req,
                                   v1::ResumeResponse* resp) override;
  grpc::ServerUnaryReactor* RetryFailed(grpc::CallbackServerContext* ctx,
                                        const v1::RetryFailedRequest* req,
                                        v1::RetryFailedResponse* resp) override;

 private:
  friend class SubmitReactor;
  friend class ListReactor;
  storage::Bank* const bank_;
  const TokenTable* const tokens_;
  const audit::Limits limits_;
  audit::WorkControl* const work_;
  std::atomic<bool> draining_{false};
  // SubmitCrops streams open (limits.max_submit_streams, limits.max_submit_streams_per_token).
  StreamSlots submit_slots_;
  // WatchProgress streams open (limits.max_watchers_per_token; admins too, no total).
  StreamSlots watch_slots_;
  std::unique_ptr<AuditRecordCache> cache_;  // BatchGetAudits' read path
  // WatchProgress's figures, one query per tick for every watcher (not on ticker_'s thread).
  std::unique_ptr<ProgressBoard> board_;
  Ticker ticker_;
  // SubmitCrops' image checks (limits.image_check_threads), off gRPC's threads. Last member:
  // destroyed first, it finishes the checks still queued while the rest is alive.
  std::unique_ptr<audit::TaskPool> image_checks_;
};

}  // namespace visa::server

#endif  // VISA_SERVER_AUDIT_SERVICE_H_

// The visa.v1.AuditService and grpc.health.v1.Health handlers, on gRPC's callback API: no
// thread per call; unary calls run their (short) bank read on gRPC's callback threads, the
// streams are reactors, and the watching streams are driven by one shared Ticker.
//
//   AuditServiceImpl service(bank, &tokens, limits, worker /*or nullptr*/);
//   HealthServiceImpl health(&tokens, &service);
//   builder.RegisterService(&service); builder.RegisterService(&health);
//
// Every RPC first checks the caller's token for its role (server/auth.h). Bad input is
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

#include "grpc/health/v1/health.grpc.pb.h"
#include "server/audit_record_cache.h"
#include "server/auth.h"
#include "server/limits.h"
#include "server/ticker.h"
#include "server/work_control.h"
#include "storage/bank.h"
#include "visa/v1/audit_service.grpc.pb.h"

namespace visa::server {

// The role each RPC needs (docs/service.md's table).
Role RequiredRole(std::string_view method);  // e.g. "SubmitCrops" -> kWriter

// BatchGetAudits is a raw method (its request parsed in the handler, its response the
// serialized bytes of AuditRecordCache); the wire format is visa.v1's as for every other RPC.
class AuditServiceImpl final : public v1::AuditService::WithRawCallbackMethod_BatchGetAudits<
                                   v1::AuditService::CallbackService> {
 public:
  // cache_bytes: the most record bytes BatchGetAudits keeps in memory (0 = none; see
  // server/audit_record_cache.h).
  AuditServiceImpl(storage::Bank* bank, const TokenTable* tokens, Limits limits, WorkControl* work,
                   int64_t cache_bytes = 0);
  ~AuditServiceImpl() override;

  // Once set, health reports NOT_SERVING and progress reports draining.
  void SetDraining() { draining_ = true; }
  bool draining() const { return draining_; }
  // Whether the bank takes the server's writes: not read-only, not draining, and the workers
  // meet no storage fault (health service kBankWritesHealthService).
  bool bank_writes_ok() const;

  // Fills the counts from the bank and the live figures from the workers.
  Status FillProgress(v1::Progress* p) const;

  const TokenTable& tokens() const { return *tokens_; }
  Ticker& ticker() { return ticker_; }

  grpc::ServerReadReactor<v1::Crop>* SubmitCrops(grpc::CallbackServerContext* ctx,
                                                 v1::SubmitSummary* summary) override;
  grpc::ServerUnaryReactor* GetProgress(grpc::CallbackServerContext* ctx,
                                        const v1::GetProgressRequest* req,
                                        v1::Progress* resp) override;
  grpc::ServerWriteReactor<v1::Progress>* WatchProgress(
      grpc::CallbackServerContext* ctx, const v1::WatchProgressRequest* req) override;
  grpc::ServerUnaryReactor* GetAudit(grpc::CallbackServerContext* ctx,
                                     const v1::GetAuditRequest* req,
                                     v1::AuditRecord* resp) override;
  grpc::ServerUnaryReactor* BatchGetAudits(grpc::CallbackServerContext* ctx,
                                           const grpc::ByteBuffer* request,
                                           grpc::ByteBuffer* response) override;
  grpc::ServerWriteReactor<v1::ListAuditsPage>* ListAudits(
      grpc::CallbackServerContext* ctx, const v1::ListAuditsRequest* req) override;
  grpc::ServerUnaryReactor* GetStats(grpc::CallbackServerContext* ctx,
                                     const v1::GetStatsRequest* req, v1::Stats* resp) override;
  grpc::ServerUnaryReactor* Pause(grpc::CallbackServerContext* ctx, const v1::PauseRequest* req,
                                  v1::AdminReply* resp) override;
  grpc::ServerUnaryReactor* Resume(grpc::CallbackServerContext* ctx, const v1::ResumeRequest* req,
                                   v1::AdminReply* resp) override;
  grpc::ServerUnaryReactor* RetryFailed(grpc::CallbackServerContext* ctx,
                                        const v1::RetryFailedRequest* req,
                                        v1::RetryFailedReply* resp) override;

 private:
  friend class SubmitReactor;
  friend class ListReactor;
  storage::Bank* const bank_;
  const TokenTable* const tokens_;
  const Limits limits_;
  WorkControl* const work_;
  std::atomic<bool> draining_{false};
  std::unique_ptr<AuditRecordCache> cache_;  // BatchGetAudits' read path
  Ticker ticker_;
};

class HealthServiceImpl final : public grpc::health::v1::Health::CallbackService {
 public:
  // Serves "" (the server) and "visa.v1.AuditService"; other names are NOT_FOUND (Check) or
  // SERVICE_UNKNOWN (Watch), as the protocol says.
  explicit HealthServiceImpl(AuditServiceImpl* service) : service_(service) {}

  grpc::ServerUnaryReactor* Check(grpc::CallbackServerContext* ctx,
                                  const grpc::health::v1::HealthCheckRequest* req,
                                  grpc::health::v1::HealthCheckResponse* resp) override;
  grpc::ServerWriteReactor<grpc::health::v1::HealthCheckResponse>* Watch(
      grpc::CallbackServerContext* ctx, const grpc::health::v1::HealthCheckRequest* req) override;

 private:
  AuditServiceImpl* const service_;
};

}  // namespace visa::server

#endif  // VISA_SERVER_AUDIT_SERVICE_H_

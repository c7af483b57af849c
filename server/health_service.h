// The grpc.health.v1.Health service of the audit server. It needs no token: a readiness probe
// (Kubernetes' native grpc probe) sends no headers, and the answer says only SERVING,
// NOT_SERVING or unknown.
//
//   AuditServiceImpl service(bank, &tokens, limits, worker /*or nullptr*/);
//   HealthServiceImpl health(&service);
//   builder.RegisterService(&service); builder.RegisterService(&health);
//
// Ownership: borrows the audit service; it must outlive the gRPC server.
// Thread safety: all handlers may run concurrently.
#ifndef VISA_SERVER_HEALTH_SERVICE_H_
#define VISA_SERVER_HEALTH_SERVICE_H_

#include "grpc/health/v1/health.grpc.pb.h"

namespace visa::server {

class AuditServiceImpl;

// The health service name of the workers (HealthServiceImpl).
inline constexpr char kWorkersHealthName[] = "visa.workers";
// The health service name that says whether the bank takes writes (a full disk turns it
// NOT_SERVING while queries, and so "" and visa.v1.AuditService, keep SERVING).
inline constexpr char kBankWritesHealthName[] = "visa.bank.writes";

class HealthServiceImpl final : public grpc::health::v1::Health::CallbackService {
 public:
  // Serves "" (the server) and "visa.v1.AuditService": SERVING unless draining, whatever the
  // VLM endpoints do (queries are served without them); kBankWritesHealthName: SERVING while
  // the bank takes writes; and, on a server with workers, kWorkersHealthName: NOT_SERVING also
  // while no VLM endpoint answers. Other names are NOT_FOUND (Check) or SERVICE_UNKNOWN
  // (Watch), as the protocol says.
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

#endif  // VISA_SERVER_HEALTH_SERVICE_H_

#include "server/health_service.h"

#include <optional>
#include <string>

#include "server/audit_service.h"
#include "server/grpc_edge.h"
#include "server/stream_reactors.h"

namespace visa::server {
namespace {

using grpc::CallbackServerContext;
using grpc::health::v1::HealthCheckResponse;

std::optional<HealthCheckResponse::ServingStatus> HealthOf(const AuditServiceImpl& s,
                                                           const std::string& service) {
  if (service == kWorkersHealthName) {
    if (s.work() == nullptr) return std::nullopt;  // a server without workers
    return s.draining() || !s.work()->Blocked().empty() ? HealthCheckResponse::NOT_SERVING
                                                        : HealthCheckResponse::SERVING;
  }
  if (service == kBankWritesHealthName) {
    return s.bank_writes_ok() ? HealthCheckResponse::SERVING : HealthCheckResponse::NOT_SERVING;
  }
  if (!service.empty() && service != v1::AuditService::service_full_name()) return std::nullopt;
  return s.draining() ? HealthCheckResponse::NOT_SERVING : HealthCheckResponse::SERVING;
}

}  // namespace

grpc::ServerUnaryReactor* HealthServiceImpl::Check(CallbackServerContext* ctx,
                                                   const grpc::health::v1::HealthCheckRequest* req,
                                                   HealthCheckResponse* resp) {
  // No token (see health_service.h).
  if (DeadlinePassed(*ctx)) {
    return FinishUnary(ctx, Status::DeadlineExceeded("Health.Check: deadline"));
  }
  auto h = HealthOf(*service_, req->service());
  if (!h) return FinishUnary(ctx, Status::NotFound("service: unknown '" + req->service() + "'"));
  resp->set_status(*h);
  return FinishUnary(ctx, Status::Ok());
}

grpc::ServerWriteReactor<HealthCheckResponse>* HealthServiceImpl::Watch(
    CallbackServerContext* /*ctx*/, const grpc::health::v1::HealthCheckRequest* req) {
  std::string name = req->service();
  return new WatchWriter<HealthCheckResponse>(
      &service_->ticker(), std::chrono::milliseconds(100),
      [this, name, last = -1](HealthCheckResponse* r, bool* send) mutable {
        auto h = HealthOf(*service_, name);
        HealthCheckResponse::ServingStatus st = h ? *h : HealthCheckResponse::SERVICE_UNKNOWN;
        *send = static_cast<int>(st) != last;
        last = static_cast<int>(st);
        r->set_status(st);
        return Status::Ok();
      });
}

}  // namespace visa::server

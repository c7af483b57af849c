// The gRPC server of `visa serve`: only the ServerBuilder wiring. It serves
// visa.v1.AuditService, visa.v1.MetaService (GetVersion), grpc.health.v1.Health and (unless turned
// off) server reflection, on the configured address (loopback by default; port 0 picks a free
// one), with TLS when a certificate and key are given and mutual TLS when a client CA is given
// too, and with an explicit maximum message size both ways.
//
//   StatusOr<std::unique_ptr<AuditServer>> s = AuditServer::Start(config, bank, &tokens, worker);
//   Log(..., {{"port", std::to_string((*s)->port())}});
//   (*s)->Shutdown(std::chrono::seconds(5));   // stop accepting; cancel calls after 5 s
//
// Errors: INVALID_ARGUMENT (unreadable TLS file), UNAVAILABLE (cannot bind the address, naming
// it and the system's reason; a port another process holds is refused: SO_REUSEPORT is off).
// Ownership: borrows bank, tokens and work (may be null), which must outlive the server.
// Thread safety: Shutdown and SetDraining are safe from any thread.
#ifndef VISA_SERVER_AUDIT_SERVER_H_
#define VISA_SERVER_AUDIT_SERVER_H_

#include <chrono>
#include <memory>
#include <string>

#include "audit/work_control.h"
#include "config/serve_config.h"
#include "core/status.h"
#include "server/auth.h"
#include "storage/bank.h"

namespace grpc {
class Server;
}

namespace visa::server {

class AuditServiceImpl;
class HealthServiceImpl;
class MetaServiceImpl;

// OK when `listen` can be bound now (a probe socket, bound and closed again); else what Start
// returns when it cannot listen: UNAVAILABLE naming the address and the system's reason. Lets a
// caller refuse a busy port before it opens or creates anything. A unix: address is not probed.
Status CheckListenAddress(const std::string& listen);

class AuditServer {
 public:
  static StatusOr<std::unique_ptr<AuditServer>> Start(const config::ServeConfig& config,
                                                      storage::Bank* bank, const TokenTable* tokens,
                                                      audit::WorkControl* work);
  ~AuditServer();  // Shutdown(0) if not done
  AuditServer(const AuditServer&) = delete;
  AuditServer& operator=(const AuditServer&) = delete;

  int port() const { return port_; }
  bool tls() const { return tls_; }
  // How many progress count queries the WatchProgress streams have cost (benchmarks).
  int64_t progress_queries() const;
  // Health turns NOT_SERVING; progress says draining. Calls are still served.
  void SetDraining();
  // Stops accepting calls; calls still running after `deadline` are cancelled. Idempotent.
  void Shutdown(std::chrono::milliseconds deadline);

 private:
  AuditServer() = default;
  std::unique_ptr<AuditServiceImpl> service_;
  std::unique_ptr<HealthServiceImpl> health_;
  std::unique_ptr<MetaServiceImpl> meta_;
  std::unique_ptr<grpc::Server> server_;
  int port_ = 0;
  bool tls_ = false;
  bool shut_down_ = false;
};

}  // namespace visa::server

#endif  // VISA_SERVER_AUDIT_SERVER_H_

// An AuditSource over a running audit server: BatchGetAudits through the C++ client
// (client/audit_client.h), so a trainer on many GPUs fetches audits from one server. Put it
// behind an AuditFetcher for the LRU cache and prefetch.
//
//   client::ClientOptions o;  o.server = "audit-host:50051";  o.token = reader_token;
//   StatusOr<std::unique_ptr<GrpcAuditSource>> s = GrpcAuditSource::Connect(o);
//   AuditFetcher fetcher(std::move(s).value());
//
// Errors: the server's, as visa::Status (UNAVAILABLE when it cannot be reached: retry;
// UNAUTHENTICATED / PERMISSION_DENIED for a bad token). Thread safety: as AuditClient, safe for
// concurrent BatchGet calls. This is the only trainer file that includes gRPC code (through
// the client library visa::audit_client), in its own target visa::trainer_grpc.
#ifndef VISA_TRAINER_GRPC_AUDIT_SOURCE_H_
#define VISA_TRAINER_GRPC_AUDIT_SOURCE_H_

#include <memory>

#include "client/audit_client.h"
#include "trainer/audit_source.h"

namespace visa::trainer {

class GrpcAuditSource final : public AuditSource {
 public:
  static StatusOr<std::unique_ptr<GrpcAuditSource>> Connect(const client::ClientOptions& o);
  Status BatchGet(const std::vector<std::string>& keys, std::vector<AuditRecord>* found) override;
  // One Health.Check call with the token: OK when the server serves, UNAVAILABLE when it cannot
  // be reached or is draining, UNAUTHENTICATED / PERMISSION_DENIED for a bad token. Connect
  // itself never touches the network, so this is how a caller fails early and clearly.
  Status CheckServing();

 private:
  explicit GrpcAuditSource(std::unique_ptr<client::AuditClient> c) : client_(std::move(c)) {}
  std::unique_ptr<client::AuditClient> client_;
};

}  // namespace visa::trainer

#endif  // VISA_TRAINER_GRPC_AUDIT_SOURCE_H_

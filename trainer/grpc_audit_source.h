// An AuditSource over a running audit server: BatchGetAudits through the C++ client
// (client/audit_client.h), so a trainer on many GPUs fetches audits from one server. Put it
// behind an AuditFetcher for the LRU cache and prefetch. By default it asks for the training
// view (proto_convert/audit_view.h): the fields grounding, the losses and the priors read, about a
// sixth of the bytes; the raw answer, provenance and most crop fields come back empty. Ask for
// AUDIT_VIEW_FULL where a caller shows records to a person.
//
//   client::ClientOptions o;  o.server = "audit-host:50051";  o.token = reader_token;
//   StatusOr<std::unique_ptr<GrpcAuditSource>> s = GrpcAuditSource::Connect(o);
//   AuditFetcher fetcher(std::move(s).value());
//
// Errors: the server's, as visa::Status (UNAVAILABLE when it cannot be reached: retry;
// UNAUTHENTICATED / PERMISSION_DENIED for a bad token). Thread safety: as AuditClient, safe for
// concurrent BatchGet calls. This is the only trainer file that includes gRPC code (through
// the client library visa::client).
#ifndef VISA_TRAINER_GRPC_AUDIT_SOURCE_H_
#define VISA_TRAINER_GRPC_AUDIT_SOURCE_H_

#include <memory>

#include "client/audit_client.h"
#include "trainer/audit_source.h"

namespace visa::trainer {

class GrpcAuditSource final : public AuditSource {
 public:
  static StatusOr<std::unique_ptr<GrpcAuditSource>> Connect(
      const client::ClientOptions& o, v1::AuditView view = v1::AUDIT_VIEW_TRAINING);
  Status BatchGet(const std::vector<std::string>& keys, std::vector<AuditRecord>* found) override;
  // One Health.Check call, then an empty BatchGetAudits with the token (health needs none): OK
  // when the server serves, UNAVAILABLE when it cannot be reached or is draining,
  // UNAUTHENTICATED / PERMISSION_DENIED for a bad token. Connect
  // itself never touches the network, so this is how a caller fails early and clearly.
  Status CheckServing();

 private:
  GrpcAuditSource(std::unique_ptr<client::AuditClient> c, v1::AuditView view)
      : client_(std::move(c)), view_(view) {}
  std::unique_ptr<client::AuditClient> client_;
  const v1::AuditView view_;
};

}  // namespace visa::trainer

#endif  // VISA_TRAINER_GRPC_AUDIT_SOURCE_H_

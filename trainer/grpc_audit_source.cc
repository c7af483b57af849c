#include "trainer/grpc_audit_source.h"

namespace visa::trainer {

StatusOr<std::unique_ptr<GrpcAuditSource>> GrpcAuditSource::Connect(const client::ClientOptions& o,
                                                                    v1::AuditView view) {
  StatusOr<std::unique_ptr<client::AuditClient>> c = client::AuditClient::Connect(o);
  if (!c.ok()) return c.status();
  return std::unique_ptr<GrpcAuditSource>(new GrpcAuditSource(std::move(c).value(), view));
}

Status GrpcAuditSource::BatchGet(const std::vector<std::string>& keys,
                                 std::vector<AuditRecord>* found) {
  if (keys.empty()) return Status::Ok();
  StatusOr<client::AuditBatch> b = client_->BatchGetAudits(keys, view_);
  if (!b.ok()) return b.status();
  for (AuditRecord& r : b->found) found->push_back(std::move(r));
  return Status::Ok();
}

Status GrpcAuditSource::CheckServing() {
  StatusOr<std::string> h = client_->HealthCheck();
  if (!h.ok()) return h.status();
  if (*h != "SERVING") return Status::Unavailable("the audit server is " + *h);
  // Health needs no token: an empty BatchGetAudits (a reader call that reads nothing) checks it.
  v1::BatchGetAuditsResponse none;
  return client_->BatchGetRaw({}, &none, view_);
}

}  // namespace visa::trainer

// An AuditSource over a running audit server: BatchGetAudits through the C++ client
// (client/audit_client.h), so a trainer on many GPUs fetches audits from one server. Put it
// behind an AuditFetcher for the LRU cache and prefetch. By default it asks for the training
// view (proto_convert/audit_view.h): the fields grounding, the losses and the priors read, about a
// sixth of the bytes; the raw answer, provenance and most crop fields come back empty. Ask for
// AUDIT_VIEW_FULL where a caller shows records to a person. Each BatchGet asks the server (it
// caches nothing), so audits the server commits later are found by later calls; the
// AuditFetcher in front of it keeps misses for FetcherOptions::miss_lifetime.
//
//   client::ClientOptions o;  o.server = "audit-host:50051";  o.token = reader_token;
//   StatusOr<std::unique_ptr<GrpcAuditSource>> s = GrpcAuditSource::Connect(o);
//   AuditFetcher fetcher(std::move(s).value());
//
// A restart of the server does not fail a training run: BatchGet retries UNAVAILABLE and
// DEADLINE_EXCEEDED with backoff (0.1 s doubling to 2 s) for up to `retry_for` (RetryOptions),
// logging one line when an outage begins and one when it ends, however many calls wait
// through it. Errors: the server's, as visa::Status (UNAVAILABLE when it stayed unreachable for
// retry_for, the message saying so; UNAUTHENTICATED / PERMISSION_DENIED for a bad token, not
// retried). Thread safety: as AuditClient, safe for concurrent BatchGet calls; Cancel ends
// the waits of a retry. This is the only fetch file that includes gRPC code (through
// the client library visa::client).
#ifndef VISA_FETCH_GRPC_AUDIT_SOURCE_H_
#define VISA_FETCH_GRPC_AUDIT_SOURCE_H_

#include <chrono>
#include <functional>
#include <memory>
#include <string>

#include "client/audit_client.h"
#include "core/mutex.h"
#include "fetch/audit_source.h"

namespace visa::fetch {

// How long BatchGet waits for an unreachable server, and where its outage lines go.
struct RetryOptions {
  std::chrono::milliseconds retry_for{120000};  // 0: no retry
  std::function<void(const std::string&)> log;  // null: stderr
};

class GrpcAuditSource final : public AuditSource {
 public:
  static StatusOr<std::unique_ptr<GrpcAuditSource>> Connect(
      const client::ClientOptions& o, v1::AuditView view = v1::AUDIT_VIEW_TRAINING,
      RetryOptions retry = {});
  Status BatchGet(const std::vector<std::string>& keys, std::vector<AuditRecord>* found) override;
  void Cancel() override VISA_EXCLUDES(mu_);
  // One Health.Check call, then an empty BatchGetAudits with the token (health needs none): OK
  // when the server serves, UNAVAILABLE when it cannot be reached or is draining,
  // UNAUTHENTICATED / PERMISSION_DENIED for a bad token. Connect
  // itself never touches the network, so this is how a caller fails early and clearly.
  Status CheckServing();

 private:
  GrpcAuditSource(std::unique_ptr<client::AuditClient> c, v1::AuditView view, RetryOptions retry,
                  std::string server)
      : client_(std::move(c)), view_(view), retry_(std::move(retry)), server_(std::move(server)) {}
  void Log(const std::string& line) const;
  // The first failure of an outage logs it; the first success after one logs its end.
  void NoteFailure(const Status& s) VISA_EXCLUDES(mu_);
  void NoteSuccess() VISA_EXCLUDES(mu_);

  std::unique_ptr<client::AuditClient> client_;
  const v1::AuditView view_;
  const RetryOptions retry_;
  const std::string server_;
  Mutex mu_;
  CondVar cv_;
  bool cancelled_ VISA_GUARDED_BY(mu_) = false;
  bool in_outage_ VISA_GUARDED_BY(mu_) = false;
  std::chrono::steady_clock::time_point outage_start_ VISA_GUARDED_BY(mu_);
};

}  // namespace visa::fetch

#endif  // VISA_FETCH_GRPC_AUDIT_SOURCE_H_

#include "fetch/grpc_audit_source.h"

#include <algorithm>
#include <cstdio>

namespace visa::fetch {
namespace {

bool RetryableOutage(StatusCode c) {
  return c == StatusCode::kUnavailable || c == StatusCode::kDeadlineExceeded;
}

std::string Seconds(std::chrono::steady_clock::duration d) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.1f s", std::chrono::duration<double>(d).count());
  return buf;
}

}  // namespace

StatusOr<std::unique_ptr<GrpcAuditSource>> GrpcAuditSource::Connect(const client::ClientOptions& o,
                                                                    v1::AuditView view,
                                                                    RetryOptions retry) {
  StatusOr<std::unique_ptr<client::AuditClient>> c = client::AuditClient::Connect(o);
  if (!c.ok()) return c.status();
  return std::unique_ptr<GrpcAuditSource>(
      new GrpcAuditSource(std::move(c).value(), view, std::move(retry), o.server));
}

void GrpcAuditSource::Log(const std::string& line) const {
  if (retry_.log) {
    retry_.log(line);
  } else {
    std::fprintf(stderr, "visa: %s\n", line.c_str());
  }
}

void GrpcAuditSource::NoteFailure(const Status& s) {
  {
    MutexLock l(&mu_);
    if (in_outage_) return;
    in_outage_ = true;
    outage_start_ = std::chrono::steady_clock::now();
  }
  Log("audit server " + server_ + " unreachable (" + std::string(StatusCodeName(s.code())) + ": " +
      s.message() + "); retrying for up to " + Seconds(retry_.retry_for));
}

void GrpcAuditSource::NoteSuccess() {
  std::chrono::steady_clock::duration lasted;
  {
    MutexLock l(&mu_);
    if (!in_outage_) return;
    in_outage_ = false;
    lasted = std::chrono::steady_clock::now() - outage_start_;
  }
  Log("audit server " + server_ + " reachable again after " + Seconds(lasted));
}

void GrpcAuditSource::Cancel() {
  {
    MutexLock l(&mu_);
    cancelled_ = true;
  }
  cv_.NotifyAll();
}

Status GrpcAuditSource::BatchGet(const std::vector<std::string>& keys,
                                 std::vector<AuditRecord>* found) {
  if (keys.empty()) return Status::Ok();
  const auto give_up = std::chrono::steady_clock::now() + retry_.retry_for;
  std::chrono::milliseconds backoff(100);
  while (true) {
    StatusOr<client::AuditBatch> b = client_->BatchGetAudits(keys, view_);
    if (b.ok()) {
      NoteSuccess();
      for (AuditRecord& r : b->found) found->push_back(std::move(r));
      return Status::Ok();
    }
    if (!RetryableOutage(b.status().code())) return b.status();
    if (retry_.retry_for.count() <= 0) return b.status();
    NoteFailure(b.status());
    const auto now = std::chrono::steady_clock::now();
    if (now >= give_up) {
      return Status(b.status().code(), "still unreachable after " + Seconds(retry_.retry_for) +
                                           " of retries (raise retry_timeout to wait longer): " +
                                           b.status().message());
    }
    MutexLock l(&mu_);
    const auto wake = std::min(give_up, now + backoff);
    while (!cancelled_ && std::chrono::steady_clock::now() < wake) cv_.WaitUntil(&mu_, wake);
    if (cancelled_) return Status(b.status().code(), "retries cancelled: " + b.status().message());
    backoff = std::min(backoff * 2, std::chrono::milliseconds(2000));
  }
}

Status GrpcAuditSource::CheckServing() {
  StatusOr<std::string> h = client_->HealthCheck();
  if (!h.ok()) return h.status();
  if (*h != "SERVING") return Status::Unavailable("the audit server is " + *h);
  // Health needs no token: an empty BatchGetAudits (a reader call that reads nothing) checks it.
  v1::BatchGetAuditsResponse none;
  return client_->BatchGetRaw({}, &none, view_);
}

}  // namespace visa::fetch

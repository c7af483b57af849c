#include "python/py_audit_source.h"

#include <chrono>
#include <cmath>
#include <unordered_map>

#include "client/audit_client.h"
#include "fetch/bank_audit_source.h"
#include "fetch/grpc_audit_source.h"

namespace visa::python {
namespace {

// Records held in memory (tests, scripts); the last record of a key wins.
class MemoryAuditSource final : public fetch::AuditSource {
 public:
  explicit MemoryAuditSource(const std::vector<AuditRecord>& records) {
    for (const AuditRecord& r : records) by_key_.insert_or_assign(r.key(), r);
  }
  Status BatchGet(const std::vector<std::string>& keys, std::vector<AuditRecord>* found) override {
    for (const std::string& k : keys) {
      auto it = by_key_.find(k);
      if (it != by_key_.end()) found->push_back(it->second);
    }
    return Status::Ok();
  }

 private:
  std::unordered_map<std::string, AuditRecord> by_key_;  // immutable after construction
};

// "audit server host:port: UNAUTHENTICATED: unknown token": where, and the server's code by name
// (a Python user sees only the message).
Status FromServerError(const std::string& where, const Status& s) {
  return Status(s.code(),
                where + ": " + std::string(StatusCodeName(s.code())) + ": " + s.message());
}

// The fetcher of a bank or a server: misses kept for `miss_lifetime_s` seconds.
StatusOr<fetch::FetcherOptions> ChangingSourceOptions(double miss_lifetime_s) {
  if (std::isnan(miss_lifetime_s) || miss_lifetime_s < 0) {
    return Status::InvalidArgument(
        "miss_lifetime: seconds a key without an audit stays cached, from 0 (ask at every "
        "fetch) to math.inf (never ask again); got " +
        std::to_string(miss_lifetime_s));
  }
  fetch::FetcherOptions o;
  // Beyond a century is for ever (and keeps the conversion in range).
  o.miss_lifetime = miss_lifetime_s > 3.2e9
                        ? std::chrono::steady_clock::duration::max()
                        : std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                              std::chrono::duration<double>(miss_lifetime_s));
  return o;
}

// The fetcher of a source that never changes: its misses are kept for ever.
fetch::FetcherOptions FixedSourceOptions() {
  fetch::FetcherOptions o;
  o.miss_lifetime = std::chrono::steady_clock::duration::max();
  return o;
}

}  // namespace

StatusOr<std::unique_ptr<PyAuditSource>> PyAuditSource::FromJsonl(const std::string& path) {
  StatusOr<std::unique_ptr<fetch::JsonlAuditSource>> src = fetch::JsonlAuditSource::Open(path);
  if (!src.ok()) return src.status();
  std::unique_ptr<PyAuditSource> s(new PyAuditSource());
  s->origin_ = path;
  s->kind_ = "export";
  s->jsonl_ = src->get();
  s->fetcher_ = std::make_unique<fetch::AuditFetcher>(*std::move(src), FixedSourceOptions());
  return s;
}

StatusOr<std::unique_ptr<PyAuditSource>> PyAuditSource::FromBank(const std::string& dir,
                                                                 double miss_lifetime_s) {
  StatusOr<fetch::FetcherOptions> fo = ChangingSourceOptions(miss_lifetime_s);
  if (!fo.ok()) return fo.status();
  StatusOr<std::unique_ptr<fetch::BankAuditSource>> src = fetch::BankAuditSource::Open(dir);
  if (!src.ok()) return src.status();
  std::unique_ptr<PyAuditSource> s(new PyAuditSource());
  s->origin_ = dir;
  s->kind_ = "bank";
  s->fetcher_ = std::make_unique<fetch::AuditFetcher>(*std::move(src), *fo);
  return s;
}

StatusOr<std::unique_ptr<PyAuditSource>> PyAuditSource::FromServer(const ServerOptions& options) {
  const std::string where = "audit server " + options.address;
  if (options.address.find("://") != std::string::npos) {
    return Status::InvalidArgument("address: give host:port (e.g. 127.0.0.1:50051), not a URL: '" +
                                   options.address + "'");
  }
  if (options.address.find(':') == std::string::npos) {
    return Status::InvalidArgument("address: expected host:port, got '" + options.address + "'");
  }
  if (!(options.timeout_s > 0)) return Status::InvalidArgument("timeout: must be positive");
  StatusOr<fetch::FetcherOptions> fo = ChangingSourceOptions(options.miss_lifetime_s);
  if (!fo.ok()) return fo.status();
  if (!(options.retry_timeout_s >= 0) || options.retry_timeout_s > 86400 * 7) {
    return Status::InvalidArgument(
        "retry_timeout: seconds to wait through a server outage, from 0 (no retry) to 604800");
  }
  client::ClientOptions o;
  o.server = options.address;
  o.token = options.token;
  o.token_origin = "token=";
  o.token_help = "token= or token_file= (or $VISA_TOKEN)";
  if (o.token.empty()) {
    StatusOr<std::string> t = client::ReadToken(options.token_file, "token_file");
    if (!t.ok()) return t.status();
    o.token = *t;
    o.token_origin =
        !options.token_file.empty() ? "token_file " + options.token_file : "$VISA_TOKEN";
  }
  o.timeout = std::chrono::milliseconds(static_cast<int64_t>(options.timeout_s * 1000));
  o.tls_ca_file = options.tls_ca_file;
  o.tls_cert_file = options.tls_cert_file;
  o.tls_key_file = options.tls_key_file;
  o.tls_server_name = options.tls_server_name;
  if (options.view != "full" && options.view != "training") {
    return Status::InvalidArgument("view: '" + options.view + "' is not 'full' or 'training'");
  }
  fetch::RetryOptions retry;
  retry.retry_for = std::chrono::milliseconds(static_cast<int64_t>(options.retry_timeout_s * 1000));
  StatusOr<std::unique_ptr<fetch::GrpcAuditSource>> src = fetch::GrpcAuditSource::Connect(
      o, options.view == "training" ? v1::AUDIT_VIEW_TRAINING : v1::AUDIT_VIEW_FULL, retry);
  if (!src.ok()) return src.status();  // INVALID_ARGUMENT: address, TLS files
  if (options.check) {
    Status st = (*src)->CheckServing();
    if (!st.ok()) return FromServerError(where, st);
  }
  std::unique_ptr<PyAuditSource> s(new PyAuditSource());
  s->origin_ = options.address;
  s->kind_ = "server (" + options.view + " view)";
  s->error_context_ = where;
  s->fetcher_ = std::make_unique<fetch::AuditFetcher>(*std::move(src), *fo);
  return s;
}

std::unique_ptr<PyAuditSource> PyAuditSource::FromRecords(std::vector<AuditRecord> records) {
  std::unique_ptr<PyAuditSource> s(new PyAuditSource());
  s->origin_ = "<records>";
  s->kind_ = "records";
  s->fetcher_ = std::make_unique<fetch::AuditFetcher>(std::make_unique<MemoryAuditSource>(records),
                                                      FixedSourceOptions());
  s->records_ = std::move(records);
  return s;
}

Status PyAuditSource::Fetch(const std::vector<std::string>& keys,
                            std::vector<std::string>* missing) {
  StatusOr<fetch::FrameAudits> a = fetcher_->Fetch(keys);
  if (!a.ok()) {
    return error_context_.empty() ? a.status() : FromServerError(error_context_, a.status());
  }
  current_ = *std::move(a);
  if (missing != nullptr) {
    for (const std::string& k : keys) {
      if (current_.Find(k) == nullptr) missing->push_back(k);
    }
  }
  return Status::Ok();
}

int64_t PyAuditSource::size() const {
  if (records_) return static_cast<int64_t>(records_->size());
  if (jsonl_ != nullptr) return static_cast<int64_t>(jsonl_->size());
  return -1;
}

StatusOr<std::vector<AuditRecord>> PyAuditSource::AllRecords() {
  if (records_) return *records_;
  if (jsonl_ != nullptr) {
    std::vector<AuditRecord> all;
    VISA_RETURN_IF_ERROR(jsonl_->ReadAll(&all));
    return all;
  }
  return Status::FailedPrecondition(origin_ +
                                    ": the dataset confusion prior needs every audit; open "
                                    "a JSONL export of the bank (visa export) instead");
}

}  // namespace visa::python

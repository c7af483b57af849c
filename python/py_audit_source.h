// The audits a Python training loop reads: the trainer's AuditFetcher (LRU cache, negative
// caching, background prefetch; fetch/audit_fetcher.h) over an export (JSONL of
// AuditRecord), a bank directory (read-only), a running audit server (BatchGetAudits through
// fetch/grpc_audit_source.h) or records given in memory. `visa.AuditSource` in Python is a
// thin wrapper of this class.
//
// A bank or a server may gain audits while it is read (generation running): there a key
// without an audit (or with an invalid or failed one) is asked for again once
// `miss_lifetime_s` has passed (default 30 s), and Refresh() asks again at the next Fetch;
// valid and repaired records are kept (fetch/audit_fetcher.h says when the bank changes
// them). An export and records never change: their misses are kept for ever.
//
//   StatusOr<std::unique_ptr<PyAuditSource>> s = PyAuditSource::FromJsonl("audits.jsonl");
//   VISA_RETURN_IF_ERROR((*s)->Fetch(keys));   // this batch's keys: one source call at most
//   AuditLookup lookup = (*s)->Lookup();       // valid until the next Fetch
//
// Errors: the sources' (NOT_FOUND for a missing file or bank, INVALID_ARGUMENT naming the
// line of a bad JSONL record; from a server its gRPC code and message, prefixed with
// "audit server <address>": UNAUTHENTICATED / PERMISSION_DENIED for a bad token, UNAVAILABLE
// when it cannot be reached). Thread safety: Fetch and Lookup from one thread (the Python
// wrapper holds the GIL); PrefetchAsync from any.
#ifndef VISA_PYTHON_PY_AUDIT_SOURCE_H_
#define VISA_PYTHON_PY_AUDIT_SOURCE_H_

#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "core/records.h"
#include "core/status.h"
#include "fetch/audit_fetcher.h"

namespace visa::python {

// trainer::kDefaultMissLifetime in seconds: how long a bank or server source keeps a miss.
inline constexpr double kDefaultMissLifetimeS = 30;

// How to reach a running audit server (the fields of client::ClientOptions a trainer sets).
struct ServerOptions {
  std::string address;     // host:port
  std::string token;       // bearer token; "" = token_file, else $VISA_TOKEN, else none
  std::string token_file;  // first non-comment line is the token
  double timeout_s = 30;   // per RPC
  std::string tls_ca_file, tls_cert_file, tls_key_file, tls_server_name;  // "" = plaintext
  bool check = true;  // health and token checked at open: a bad token or address fails there
  // "full": every field of each record; "training": the fields grounding and the losses read,
  // about a sixth of the bytes (proto_convert/audit_view.h); anything else is INVALID_ARGUMENT.
  std::string view = "full";
  // How long a fetch waits through an outage (a server restart): UNAVAILABLE and
  // DEADLINE_EXCEEDED retried with backoff, one line on stderr per outage; 0 = no retry.
  double retry_timeout_s = 120;
  // Seconds a key without a usable audit stays cached (0: asked at every fetch; infinity: for
  // ever); negative or NaN is INVALID_ARGUMENT.
  double miss_lifetime_s = kDefaultMissLifetimeS;
};

class PyAuditSource {
 public:
  static StatusOr<std::unique_ptr<PyAuditSource>> FromJsonl(const std::string& path);
  static StatusOr<std::unique_ptr<PyAuditSource>> FromBank(
      const std::string& dir, double miss_lifetime_s = kDefaultMissLifetimeS);
  static StatusOr<std::unique_ptr<PyAuditSource>> FromServer(const ServerOptions& options);
  static std::unique_ptr<PyAuditSource> FromRecords(std::vector<AuditRecord> records);

  // Makes the records of `keys` the ones Lookup answers (cache first, then the source). When
  // `missing` is given, it receives the keys that have no audit, in request order.
  Status Fetch(const std::vector<std::string>& keys, std::vector<std::string>* missing = nullptr);
  trainer::AuditLookup Lookup() const { return current_.Lookup(); }
  // Loads `keys` into the cache in the background (the next batch's frames).
  void PrefetchAsync(std::vector<std::string> keys) { fetcher_->Prefetch(std::move(keys)); }
  void WaitForPrefetches() { fetcher_->WaitForPrefetches(); }
  // Drops the cached misses (with `records`, every cached record too): the next Fetch asks the
  // source again for them (fetch::AuditFetcher::Refresh).
  void Refresh(bool records) { fetcher_->Refresh(records); }
  fetch::FetcherStats stats() const { return fetcher_->stats(); }
  // Every record, for the dataset confusion prior: the export's or the given records;
  // FAILED_PRECONDITION for a bank or a server (read an export instead).
  StatusOr<std::vector<AuditRecord>> AllRecords();
  const std::string& origin() const { return origin_; }
  // "export", "bank", "server (full view)", "server (training view)" or "records".
  const std::string& kind() const { return kind_; }
  // The records it holds when known without reading them (an export, records), else -1.
  int64_t size() const;

 private:
  PyAuditSource() = default;
  std::string origin_;
  std::string kind_;
  std::string error_context_;  // prefixed to the source's errors ("audit server host:port")
  fetch::JsonlAuditSource* jsonl_ = nullptr;         // owned by fetcher_, when from JSONL
  std::optional<std::vector<AuditRecord>> records_;  // when from records
  std::unique_ptr<fetch::AuditFetcher> fetcher_;
  fetch::FrameAudits current_;
};

}  // namespace visa::python

#endif  // VISA_PYTHON_PY_AUDIT_SOURCE_H_

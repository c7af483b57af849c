// A C++ client of the audit service, for `visa submit`, `visa progress`, the tests and the
// trainer's audit fetcher.
//
//   ClientOptions o;
//   o.server = "127.0.0.1:50051";
//   o.token = ReadToken("~/.visa/reader.token");   // or $VISA_TOKEN
//   StatusOr<std::unique_ptr<AuditClient>> c = AuditClient::Connect(o);
//   StatusOr<AuditBatch> b = (*c)->BatchGetAudits(keys);   // any number of keys
//   for (const AuditRecord& r : b->found) ...; for (const std::string& k : b->missing) ...
//
// Every call carries the bearer token and a deadline (options.timeout, unless the call takes
// its own). Errors are visa::Status with the server's gRPC code and message (UNAUTHENTICATED,
// PERMISSION_DENIED, INVALID_ARGUMENT naming the field, NOT_FOUND, UNAVAILABLE when the server
// cannot be reached: retry). Messages say what to do next where gRPC's do not: nothing answers
// at host:port (is `visa serve` running?), a host that does not resolve, a token the server
// does not hold (and where it came from). The token is never part of a Status message.
//
// Thread safety: an AuditClient may be used from many threads at once (one gRPC channel); a
// CropSubmitter belongs to one thread.
#ifndef VISA_CLIENT_AUDIT_CLIENT_H_
#define VISA_CLIENT_AUDIT_CLIENT_H_

#include <chrono>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "core/records.h"
#include "core/status.h"
#include "visa/v1/audit_service.grpc.pb.h"

namespace visa::client {

struct ClientOptions {
  std::string server = "127.0.0.1:50051";  // host:port
  std::string token;                       // bearer token; "" = none
  // Where the token came from ("--token-file reader.token", "$VISA_TOKEN"), named when the
  // server does not know it.
  std::string token_origin;
  // How the caller gives a token ("--token-file FILE or $VISA_TOKEN"), for the same messages.
  std::string token_help;
  // TLS: the CA that signed the server's certificate (PEM file); "" = plaintext.
  std::string tls_ca_file;
  // Mutual TLS: this client's certificate chain and key (PEM files).
  std::string tls_cert_file;
  std::string tls_key_file;
  std::string tls_server_name;  // override the name checked in the server certificate
  int64_t max_message_bytes = 16 << 20;
  std::chrono::milliseconds timeout{30000};  // per unary call
  int batch_get_keys = 1024;                 // BatchGetAudits chunk (the server's maximum)
};

// The token for a command: the file's first line that is not blank or a '#' comment when `path`
// is given, else $VISA_TOKEN, else
// "". INVALID_ARGUMENT naming the flag when the file cannot be read or is empty.
StatusOr<std::string> ReadToken(const std::string& path, const std::string& flag_name);

struct AuditBatch {
  std::vector<AuditRecord> found;    // in request order
  std::vector<std::string> missing;  // keys without an audit, in request order
  // Keys whose stored audit the server cannot read back (key, the server's reason), in order.
  std::vector<std::pair<std::string, std::string>> unreadable;
};

// One SubmitCrops stream. Write crops, then Finish for the summary.
class CropSubmitter {
 public:
  virtual ~CropSubmitter() = default;
  // False when the stream broke (Finish then tells why). `replace` (an admin token only) asks
  // that a key already queued or audited with another image take this one and be audited again
  // (visa.v1.SubmitCropsRequest.replace).
  virtual bool Write(const CropRecord& record, std::string image, bool replace = false) = 0;
  virtual StatusOr<v1::SubmitCropsResponse> Finish() = 0;
};

class AuditClient {
 public:
  static StatusOr<std::unique_ptr<AuditClient>> Connect(const ClientOptions& options);

  // `view` (visa.v1.AuditView, proto_convert/audit_view.h): every field, or AUDIT_VIEW_TRAINING's
  // subset that trainers read (about a sixth of the bytes; the other fields come back empty).
  StatusOr<AuditRecord> GetAudit(const std::string& key, v1::AuditView view = v1::AUDIT_VIEW_FULL);
  // Every audited view of the instance of `key` (an instance or a view key), by view rank;
  // *chosen receives the index of the instance's chosen audit.
  StatusOr<std::vector<AuditRecord>> GetAuditViews(const std::string& key, size_t* chosen,
                                                   v1::AuditView view = v1::AUDIT_VIEW_FULL);
  // Splits `keys` into chunks of options.batch_get_keys.
  StatusOr<AuditBatch> BatchGetAudits(const std::vector<std::string>& keys,
                                      v1::AuditView view = v1::AUDIT_VIEW_FULL);
  // One BatchGetAudits RPC with the raw response (benchmarks; keys <= the server's maximum).
  Status BatchGetRaw(const std::vector<std::string>& keys, v1::BatchGetAuditsResponse* out,
                     v1::AuditView view = v1::AUDIT_VIEW_FULL);
  // Streams the matching audits; `fn` returning false stops early. *next_page_token (when given)
  // is where a later call may resume.
  Status ListAudits(const v1::ListAuditsRequest& request,
                    const std::function<bool(const AuditRecord&)>& fn,
                    std::string* next_page_token = nullptr);
  StatusOr<v1::Progress> GetProgress();
  // Calls fn with every update until fn returns false, the server ends the stream, or
  // `deadline` passes (then OK).
  Status WatchProgress(std::chrono::milliseconds interval,
                       const std::function<bool(const v1::Progress&)>& fn,
                       std::chrono::milliseconds deadline = std::chrono::hours(24 * 365));
  StatusOr<v1::GetStatsResponse> GetStats();
  Status Pause();
  Status Resume();
  StatusOr<int64_t> RetryFailed();
  // "SERVING", "NOT_SERVING", ... of grpc.health.v1 for `service` ("" = the server).
  StatusOr<std::string> HealthCheck(const std::string& service = "");

  // A SubmitCrops stream with `deadline` for the whole stream.
  std::unique_ptr<CropSubmitter> StartSubmit(std::chrono::milliseconds deadline);

  const ClientOptions& options() const { return options_; }
  v1::AuditService::Stub* stub() { return stub_.get(); }
  // A context with the token and the default deadline (for raw stub calls).
  void PrepareContext(grpc::ClientContext* ctx) const;
  void PrepareContext(grpc::ClientContext* ctx, std::chrono::milliseconds deadline) const;

 private:
  AuditClient() = default;
  ClientOptions options_;
  std::shared_ptr<grpc::Channel> channel_;
  std::unique_ptr<v1::AuditService::Stub> stub_;
};

}  // namespace visa::client

#endif  // VISA_CLIENT_AUDIT_CLIENT_H_

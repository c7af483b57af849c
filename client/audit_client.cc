#include "client/audit_client.h"

#include <grpcpp/grpcpp.h>

#include <cstdlib>
#include <sstream>

#include "fileio/regular_file.h"
#include "grpc/health/v1/health.grpc.pb.h"
#include "proto_convert/proto_convert.h"

namespace visa::client {
namespace {

bool Contains(const std::string& s, const char* part) { return s.find(part) != std::string::npos; }

// The server's status with what to do next where the bare gRPC text does not say it: nothing
// listening, a name that does not resolve, a token the server does not hold.
Status FromGrpc(const grpc::Status& s, const ClientOptions& o) {
  if (s.ok()) return Status::Ok();
  const StatusCode code = static_cast<StatusCode>(static_cast<int>(s.error_code()));
  const std::string& m = s.error_message();
  std::string hint;
  if (code == StatusCode::kUnavailable) {
    if (Contains(m, "DNS") || Contains(m, "resolve") || Contains(m, "C-ares")) {
      hint =
          "the host of '" + o.server + "' does not resolve; give host:port (e.g. 127.0.0.1:50051)";
    } else if (Contains(m, "failed to connect") || Contains(m, "Connection refused") ||
               Contains(m, "connections to all backends failing")) {
      hint = "nothing answers at " + o.server + "; is `visa serve` running there?";
    }
  } else if (code == StatusCode::kUnauthenticated) {
    // The server's words first ("unknown token", "missing 'authorization ...'"), then ours.
    const std::string how = o.token_help.empty() ? "a token" : o.token_help;
    if (o.token.empty()) return Status(code, m + "; no token was sent: give one with " + how);
    return Status(code, m + "; the token from " +
                            (o.token_origin.empty() ? std::string("the caller") : o.token_origin) +
                            " is not in the server's tokens files: add it to the reader, writer "
                            "or admin tokens file of `visa serve` (auth section of its config) "
                            "and restart the server, or give another with " +
                            how);
  }
  if (hint.empty()) return Status(code, m);
  return Status(code, hint + " (" + m + ")");
}

StatusOr<std::string> ReadWhole(const std::string& path, const char* what) {
  StatusOr<std::string> text = fileio::ReadFileToString(path);
  if (!text.ok()) return Status::InvalidArgument(std::string(what) + ": cannot read " + path);
  return text;
}

class StreamSubmitter final : public CropSubmitter {
 public:
  StreamSubmitter(const AuditClient& c, v1::AuditService::Stub* stub,
                  std::chrono::milliseconds deadline)
      : options_(c.options()) {
    c.PrepareContext(&ctx_, deadline);
    writer_ = stub->SubmitCrops(&ctx_, &summary_);
  }
  bool Write(const CropRecord& record, std::string image, bool replace) override {
    if (broken_) return false;
    crop_.Clear();
    proto_convert::ToProto(record, crop_.mutable_record());
    crop_.set_image(std::move(image));
    crop_.set_replace(replace);
    // Most writes may wait in gRPC's buffer to go out with the next ones (fewer frames and
    // system calls per crop); every kFlushEvery-th goes out at once with what is buffered.
    grpc::WriteOptions wo;
    if (++written_ % kFlushEvery != 0) wo.set_buffer_hint();
    if (!writer_->Write(crop_, wo)) broken_ = true;
    return !broken_;
  }
  StatusOr<v1::SubmitCropsResponse> Finish() override {
    if (!broken_) writer_->WritesDone();
    grpc::Status s = writer_->Finish();
    if (!s.ok()) return FromGrpc(s, options_);
    return summary_;
  }

 private:
  const ClientOptions& options_;
  grpc::ClientContext ctx_;
  static constexpr int64_t kFlushEvery = 8;
  v1::SubmitCropsResponse summary_;
  v1::SubmitCropsRequest crop_;
  int64_t written_ = 0;
  std::unique_ptr<grpc::ClientWriter<v1::SubmitCropsRequest>> writer_;
  bool broken_ = false;
};

}  // namespace

StatusOr<std::string> ReadToken(const std::string& path, const std::string& flag_name) {
  std::string token;
  if (!path.empty()) {
    StatusOr<std::string> text = ReadWhole(path, flag_name.c_str());
    if (!text.ok()) return text.status();
    // The first line that is not blank or a '#' comment (a server token file works too).
    std::istringstream in(*text);
    for (std::string line; std::getline(in, line);) {
      size_t a = line.find_first_not_of(" \t\r");
      if (a == std::string::npos || line[a] == '#') continue;
      token = line;
      break;
    }
  } else if (const char* env = std::getenv("VISA_TOKEN")) {
    token = env;
  } else {
    return std::string();
  }
  while (!token.empty() && (token.back() == '\r' || token.back() == ' ' || token.back() == '\t')) {
    token.pop_back();
  }
  size_t start = token.find_first_not_of(" \t");
  token = start == std::string::npos ? "" : token.substr(start);
  if (token.empty()) {
    return Status::InvalidArgument(path.empty() ? std::string("$VISA_TOKEN: empty")
                                                : flag_name + ": " + path + " holds no token");
  }
  return token;
}

StatusOr<std::unique_ptr<AuditClient>> AuditClient::Connect(const ClientOptions& options) {
  if (options.server.find("://") != std::string::npos) {
    return Status::InvalidArgument("--server: give host:port (e.g. 127.0.0.1:50051), not a URL: '" +
                                   options.server + "'");
  }
  if (options.server.find(':') == std::string::npos) {
    return Status::InvalidArgument("--server: expected host:port, got '" + options.server + "'");
  }
  // "127.0.0.1:" or "host:http": said here, not as nothing answering at "127.0.0.1:".
  const std::string port = options.server.substr(options.server.rfind(':') + 1);
  if (port.empty() || port.size() > 5 ||
      port.find_first_not_of("0123456789") != std::string::npos || std::stoi(port) < 1 ||
      std::stoi(port) > 65535) {
    return Status::InvalidArgument("--server: expected host:port with a port in [1, 65535], got '" +
                                   options.server + "'");
  }
  std::shared_ptr<grpc::ChannelCredentials> creds = grpc::InsecureChannelCredentials();
  if (!options.tls_ca_file.empty()) {
    grpc::SslCredentialsOptions ssl;
    StatusOr<std::string> ca = ReadWhole(options.tls_ca_file, "--tls-ca");
    if (!ca.ok()) return ca.status();
    ssl.pem_root_certs = *ca;
    if (!options.tls_cert_file.empty()) {
      StatusOr<std::string> cert = ReadWhole(options.tls_cert_file, "--tls-cert");
      if (!cert.ok()) return cert.status();
      StatusOr<std::string> key = ReadWhole(options.tls_key_file, "--tls-key");
      if (!key.ok()) return key.status();
      ssl.pem_cert_chain = *cert;
      ssl.pem_private_key = *key;
    }
    creds = grpc::SslCredentials(ssl);
  }
  grpc::ChannelArguments args;
  args.SetMaxReceiveMessageSize(static_cast<int>(options.max_message_bytes));
  args.SetMaxSendMessageSize(static_cast<int>(options.max_message_bytes));
  if (!options.tls_server_name.empty()) {
    args.SetSslTargetNameOverride(options.tls_server_name);
  }
  std::unique_ptr<AuditClient> c(new AuditClient());
  c->options_ = options;
  c->channel_ = grpc::CreateCustomChannel(options.server, creds, args);
  c->stub_ = v1::AuditService::NewStub(c->channel_);
  return c;
}

void AuditClient::PrepareContext(grpc::ClientContext* ctx) const {
  PrepareContext(ctx, options_.timeout);
}

void AuditClient::PrepareContext(grpc::ClientContext* ctx,
                                 std::chrono::milliseconds deadline) const {
  if (!options_.token.empty()) ctx->AddMetadata("authorization", "Bearer " + options_.token);
  ctx->set_deadline(std::chrono::system_clock::now() + deadline);
}

StatusOr<AuditRecord> AuditClient::GetAudit(const std::string& key, v1::AuditView view) {
  grpc::ClientContext ctx;
  PrepareContext(&ctx);
  v1::GetAuditRequest req;
  req.set_audit_key(key);
  req.set_view(view);
  v1::GetAuditResponse resp;
  grpc::Status s = stub_->GetAudit(&ctx, req, &resp);
  if (!s.ok()) return FromGrpc(s, options_);
  return proto_convert::FromProto(resp.record());
}

StatusOr<std::vector<AuditRecord>> AuditClient::GetAuditViews(const std::string& key,
                                                              size_t* chosen, v1::AuditView view) {
  grpc::ClientContext ctx;
  PrepareContext(&ctx);
  v1::GetAuditRequest req;
  req.set_audit_key(key);
  req.set_view(view);
  req.set_include_views(true);
  v1::GetAuditResponse resp;
  grpc::Status s = stub_->GetAudit(&ctx, req, &resp);
  if (!s.ok()) return FromGrpc(s, options_);
  std::vector<AuditRecord> out;
  for (const v1::AuditRecord& v : resp.views()) {
    StatusOr<AuditRecord> a = proto_convert::FromProto(v);
    if (!a.ok()) return a.status().WithContext("GetAudit: server sent a bad view");
    out.push_back(std::move(a).value());
  }
  const int32_t c = resp.chosen_view_index();
  if (c < 0 || (!out.empty() && static_cast<size_t>(c) >= out.size())) {
    return Status::Internal("GetAudit: server sent chosen_view_index " + std::to_string(c) +
                            " for " + std::to_string(out.size()) + " views");
  }
  if (chosen) *chosen = static_cast<size_t>(c);
  return out;
}

Status AuditClient::BatchGetRaw(const std::vector<std::string>& keys,
                                v1::BatchGetAuditsResponse* out, v1::AuditView view) {
  grpc::ClientContext ctx;
  PrepareContext(&ctx);
  v1::BatchGetAuditsRequest req;
  req.set_view(view);
  req.mutable_audit_keys()->Reserve(static_cast<int>(keys.size()));
  for (const std::string& k : keys) req.add_audit_keys(k);
  return FromGrpc(stub_->BatchGetAudits(&ctx, req, out), options_);
}

StatusOr<AuditBatch> AuditClient::BatchGetAudits(const std::vector<std::string>& keys,
                                                 v1::AuditView view) {
  AuditBatch out;
  size_t chunk = static_cast<size_t>(std::max(1, options_.batch_get_keys));
  for (size_t i = 0; i < keys.size(); i += chunk) {
    std::vector<std::string> part(
        keys.begin() + static_cast<std::ptrdiff_t>(i),
        keys.begin() + static_cast<std::ptrdiff_t>(std::min(keys.size(), i + chunk)));
    v1::BatchGetAuditsResponse resp;
    VISA_RETURN_IF_ERROR(BatchGetRaw(part, &resp, view));
    for (const v1::AuditRecord& r : resp.records()) {
      StatusOr<AuditRecord> a = proto_convert::FromProto(r);
      if (!a.ok()) return a.status().WithContext("BatchGetAudits: server sent a bad record");
      out.found.push_back(std::move(*a));
    }
    for (const std::string& k : resp.missing_keys()) out.missing.push_back(k);
    for (const v1::UnreadableAudit& u : resp.unreadable()) {
      out.unreadable.emplace_back(u.audit_key(), u.error());
    }
  }
  return out;
}

Status AuditClient::ListAudits(const v1::ListAuditsRequest& request,
                               const std::function<bool(const AuditRecord&)>& fn,
                               std::string* next_page_token) {
  grpc::ClientContext ctx;
  PrepareContext(&ctx, std::chrono::hours(24));
  std::unique_ptr<grpc::ClientReader<v1::ListAuditsResponse>> reader =
      stub_->ListAudits(&ctx, request);
  v1::ListAuditsResponse page;
  bool stopped = false;
  while (!stopped && reader->Read(&page)) {
    for (const v1::AuditRecord& r : page.records()) {
      StatusOr<AuditRecord> a = proto_convert::FromProto(r);
      if (!a.ok()) return a.status().WithContext("ListAudits: server sent a bad record");
      if (!fn(*a)) {
        stopped = true;
        break;
      }
    }
    if (next_page_token) *next_page_token = page.next_page_token();
  }
  if (stopped) {
    ctx.TryCancel();
    reader->Finish();
    return Status::Ok();
  }
  return FromGrpc(reader->Finish(), options_);
}

StatusOr<v1::Progress> AuditClient::GetProgress() {
  grpc::ClientContext ctx;
  PrepareContext(&ctx);
  v1::GetProgressResponse p;
  grpc::Status s = stub_->GetProgress(&ctx, v1::GetProgressRequest(), &p);
  if (!s.ok()) return FromGrpc(s, options_);
  return std::move(*p.mutable_progress());
}

Status AuditClient::WatchProgress(std::chrono::milliseconds interval,
                                  const std::function<bool(const v1::Progress&)>& fn,
                                  std::chrono::milliseconds deadline) {
  grpc::ClientContext ctx;
  PrepareContext(&ctx, deadline);
  v1::WatchProgressRequest req;
  req.set_interval_ms(static_cast<int32_t>(interval.count()));
  std::unique_ptr<grpc::ClientReader<v1::WatchProgressResponse>> reader =
      stub_->WatchProgress(&ctx, req);
  v1::WatchProgressResponse p;
  while (reader->Read(&p)) {
    if (!fn(p.progress())) {
      ctx.TryCancel();
      reader->Finish();
      return Status::Ok();
    }
  }
  grpc::Status s = reader->Finish();
  if (s.error_code() == grpc::StatusCode::DEADLINE_EXCEEDED) return Status::Ok();
  return FromGrpc(s, options_);
}

StatusOr<v1::GetStatsResponse> AuditClient::GetStats() {
  grpc::ClientContext ctx;
  PrepareContext(&ctx);
  v1::GetStatsResponse out;
  grpc::Status s = stub_->GetStats(&ctx, v1::GetStatsRequest(), &out);
  if (!s.ok()) return FromGrpc(s, options_);
  return out;
}

Status AuditClient::Pause() {
  grpc::ClientContext ctx;
  PrepareContext(&ctx);
  v1::PauseResponse r;
  return FromGrpc(stub_->Pause(&ctx, v1::PauseRequest(), &r), options_);
}

Status AuditClient::Resume() {
  grpc::ClientContext ctx;
  PrepareContext(&ctx);
  v1::ResumeResponse r;
  return FromGrpc(stub_->Resume(&ctx, v1::ResumeRequest(), &r), options_);
}

StatusOr<int64_t> AuditClient::RetryFailed() {
  grpc::ClientContext ctx;
  PrepareContext(&ctx);
  v1::RetryFailedResponse r;
  grpc::Status s = stub_->RetryFailed(&ctx, v1::RetryFailedRequest(), &r);
  if (!s.ok()) return FromGrpc(s, options_);
  return r.requeued();
}

StatusOr<std::string> AuditClient::HealthCheck(const std::string& service) {
  auto stub = grpc::health::v1::Health::NewStub(channel_);
  grpc::ClientContext ctx;
  PrepareContext(&ctx);
  grpc::health::v1::HealthCheckRequest req;
  req.set_service(service);
  grpc::health::v1::HealthCheckResponse resp;
  grpc::Status s = stub->Check(&ctx, req, &resp);
  if (!s.ok()) return FromGrpc(s, options_);
  return grpc::health::v1::HealthCheckResponse::ServingStatus_Name(resp.status());
}

std::unique_ptr<CropSubmitter> AuditClient::StartSubmit(std::chrono::milliseconds deadline) {
  return std::make_unique<StreamSubmitter>(*this, stub_.get(), deadline);
}

}  // namespace visa::client

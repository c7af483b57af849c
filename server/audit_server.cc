#include "server/audit_server.h"

#include <grpcpp/ext/proto_server_reflection_plugin.h>
#include <grpcpp/grpcpp.h>

#include <netdb.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>

#include "core/checked_number.h"
#include "fileio/regular_file.h"
#include "server/audit_service.h"
#include "server/meta_service.h"

namespace visa::server {
namespace {

StatusOr<std::string> ReadPem(const std::string& path, const std::string& option) {
  StatusOr<std::string> pem = fileio::ReadFileToString(path);
  if (!pem.ok()) return Status::InvalidArgument(option + ": cannot read " + path);
  if (pem->find("-----BEGIN") == std::string::npos) {
    return Status::InvalidArgument(option + ": " + path + " is not a PEM file");
  }
  return pem;
}

// Why `listen` ("host:port", "[v6]:port") cannot be bound: binds it once the way gRPC does
// (SO_REUSEADDR, no SO_REUSEPORT) and returns the system's reason, or "" when it binds.
std::string BindError(const std::string& listen) {
  size_t colon = listen.rfind(':');
  if (colon == std::string::npos) return "expected host:port";
  std::string host = listen.substr(0, colon), port = listen.substr(colon + 1);
  if (host.size() >= 2 && host.front() == '[' && host.back() == ']') {
    host = host.substr(1, host.size() - 2);
  }
  addrinfo hints{};
  hints.ai_family = AF_UNSPEC;
  hints.ai_socktype = SOCK_STREAM;
  hints.ai_flags = AI_PASSIVE;
  addrinfo* res = nullptr;
  if (int rc = getaddrinfo(host.empty() ? nullptr : host.c_str(), port.c_str(), &hints, &res);
      rc != 0) {
    return gai_strerror(rc);
  }
  std::string why;
  for (addrinfo* a = res; a != nullptr; a = a->ai_next) {
    int fd = socket(a->ai_family, a->ai_socktype, a->ai_protocol);
    if (fd < 0) continue;
    int one = 1;
    setsockopt(fd, SOL_SOCKET, SO_REUSEADDR, &one, sizeof one);
    if (bind(fd, a->ai_addr, a->ai_addrlen) != 0 && why.empty()) why = std::strerror(errno);
    close(fd);
  }
  freeaddrinfo(res);
  return why;
}

}  // namespace

Status CheckListenAddress(const std::string& listen) {
  // gRPC's other address schemes ("unix:/run/visa.sock") are gRPC's to bind.
  if (listen.rfind("unix:", 0) == 0 || listen.rfind("unix-abstract:", 0) == 0) {
    return Status::Ok();
  }
  std::string why = BindError(listen);
  if (why.empty()) return Status::Ok();
  if (why == std::strerror(EADDRINUSE)) {
    why +=
        " (another process, perhaps another `visa serve`, listens there: stop it or choose "
        "another server.listen)";
  }
  return Status::Unavailable("server.listen: cannot listen on " + listen + ": " + why);
}

StatusOr<std::unique_ptr<AuditServer>> AuditServer::Start(const config::ServeConfig& config,
                                                          storage::Bank* bank,
                                                          const TokenTable* tokens,
                                                          audit::WorkControl* work) {
  std::shared_ptr<grpc::ServerCredentials> creds = grpc::InsecureServerCredentials();
  bool tls = false;
  if (!config.tls_cert.empty()) {
    StatusOr<std::string> cert = ReadPem(config.tls_cert, "tls.cert");
    if (!cert.ok()) return cert.status();
    StatusOr<std::string> key = ReadPem(config.tls_key, "tls.key");
    if (!key.ok()) return key.status();
    grpc::SslServerCredentialsOptions opts;
    opts.pem_key_cert_pairs.push_back({*key, *cert});
    if (!config.tls_client_ca.empty()) {
      StatusOr<std::string> ca = ReadPem(config.tls_client_ca, "tls.client_ca");
      if (!ca.ok()) return ca.status();
      opts.pem_root_certs = *ca;
      opts.client_certificate_request = GRPC_SSL_REQUEST_AND_REQUIRE_CLIENT_CERTIFICATE_AND_VERIFY;
    }
    creds = grpc::SslServerCredentials(opts);
    tls = true;
  }

  std::unique_ptr<AuditServer> s(new AuditServer());
  s->tls_ = tls;
  s->service_ =
      std::make_unique<AuditServiceImpl>(bank, tokens, config.limits, work, config.cache_mb << 20);
  s->health_ = std::make_unique<HealthServiceImpl>(s->service_.get());
  s->meta_ = std::make_unique<MetaServiceImpl>(tokens);

  if (config.reflection) grpc::reflection::InitProtoReflectionServerBuilderPlugin();
  grpc::ServerBuilder b;
  b.AddListeningPort(config.listen, creds, &s->port_);
  // gRPC sets SO_REUSEPORT by default: a second server on a port in use would then start too,
  // and clients would reach either at random. Binding a port in use must fail instead.
  b.AddChannelArgument(GRPC_ARG_ALLOW_REUSEPORT, 0);
  // Without BDP probing a stream's receive window stays at gRPC's initial 64 KiB (grown only to
  // take the message being read): a SubmitCrops stream refused past limits.max_submit_streams
  // whose client goes on sending cannot park megabytes in the server per stream.
  b.AddChannelArgument(GRPC_ARG_HTTP2_BDP_PROBE, 0);
  // Keepalive: a connection whose peer vanished (a half-open TCP connection holds its streams,
  // and their slots, for ever) is dropped once the server's ping goes unanswered; clients'
  // own keepalive pings are accepted down to keepalive_min_client_interval_s, with or without a
  // call, instead of being answered with GOAWAY too_many_pings (gRPC's default: 5 minutes).
  auto millis = [](double s) { return static_cast<int>(MillisOfSeconds(s).value_or(0)); };
  b.AddChannelArgument(GRPC_ARG_KEEPALIVE_TIME_MS, millis(config.keepalive_time_s));
  b.AddChannelArgument(GRPC_ARG_KEEPALIVE_TIMEOUT_MS, millis(config.keepalive_timeout_s));
  b.AddChannelArgument(GRPC_ARG_KEEPALIVE_PERMIT_WITHOUT_CALLS, 1);
  b.AddChannelArgument(GRPC_ARG_HTTP2_MIN_RECV_PING_INTERVAL_WITHOUT_DATA_MS,
                       millis(config.keepalive_min_client_interval_s));
  b.AddChannelArgument(GRPC_ARG_HTTP2_MAX_PINGS_WITHOUT_DATA, 0);  // the server's pings: no cap
  b.SetMaxReceiveMessageSize(static_cast<int>(config.limits.max_message_bytes));
  b.SetMaxSendMessageSize(static_cast<int>(config.limits.max_message_bytes));
  b.RegisterService(s->service_.get());
  b.RegisterService(s->health_.get());
  b.RegisterService(s->meta_.get());
  s->server_ = b.BuildAndStart();
  if (s->server_ == nullptr || s->port_ == 0) {
    Status why = CheckListenAddress(config.listen);
    return why.ok() ? Status::Unavailable("server.listen: cannot listen on " + config.listen) : why;
  }
  return s;
}

AuditServer::~AuditServer() { Shutdown(std::chrono::milliseconds(0)); }

void AuditServer::SetDraining() { service_->SetDraining(); }

int64_t AuditServer::progress_queries() const { return service_->progress_queries(); }

void AuditServer::Shutdown(std::chrono::milliseconds deadline) {
  if (shut_down_ || server_ == nullptr) return;
  shut_down_ = true;
  service_->SetDraining();
  server_->Shutdown(std::chrono::system_clock::now() + deadline);
  server_->Wait();
}

}  // namespace visa::server

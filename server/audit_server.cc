#include "server/audit_server.h"

#include <grpcpp/ext/proto_server_reflection_plugin.h>
#include <grpcpp/grpcpp.h>

#include <fstream>
#include <sstream>

#include "server/audit_service.h"
#include "server/meta_service.h"

namespace visa::server {
namespace {

StatusOr<std::string> ReadPem(const std::string& path, const std::string& option) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return Status::InvalidArgument(option + ": cannot read " + path);
  std::ostringstream s;
  s << in.rdbuf();
  if (s.str().find("-----BEGIN") == std::string::npos) {
    return Status::InvalidArgument(option + ": " + path + " is not a PEM file");
  }
  return s.str();
}

}  // namespace

StatusOr<std::unique_ptr<AuditServer>> AuditServer::Start(const ServeConfig& config,
                                                          storage::Bank* bank,
                                                          const TokenTable* tokens,
                                                          WorkControl* work) {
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
  b.SetMaxReceiveMessageSize(static_cast<int>(config.limits.max_message_bytes));
  b.SetMaxSendMessageSize(static_cast<int>(config.limits.max_message_bytes));
  b.RegisterService(s->service_.get());
  b.RegisterService(s->health_.get());
  b.RegisterService(s->meta_.get());
  s->server_ = b.BuildAndStart();
  if (s->server_ == nullptr || s->port_ == 0) {
    return Status::Unavailable("server.listen: cannot listen on " + config.listen);
  }
  return s;
}

AuditServer::~AuditServer() { Shutdown(std::chrono::milliseconds(0)); }

void AuditServer::SetDraining() { service_->SetDraining(); }

void AuditServer::Shutdown(std::chrono::milliseconds deadline) {
  if (shut_down_ || server_ == nullptr) return;
  shut_down_ = true;
  service_->SetDraining();
  server_->Shutdown(std::chrono::system_clock::now() + deadline);
  server_->Wait();
}

}  // namespace visa::server

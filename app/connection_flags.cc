#include "app/connection_flags.h"

#include <cstdlib>

namespace visa::app {

void ConnectionFlags::Register(cli::FlagSet* flags) {
  const char* env = std::getenv("VISA_SERVER");
  env_server_ = env == nullptr ? "" : env;
  if (!env_server_.empty()) server = env_server_;
  flags->String("server", &server, "audit server host:port (default: $VISA_SERVER if set)");
  flags->String("token-file", &token_file,
                "file holding the bearer token (first line not blank or #; default: $VISA_TOKEN)");
  flags->String("tls-ca", &tls_ca, "PEM CA of the server's certificate (turns TLS on)");
  flags->String("tls-cert", &tls_cert, "PEM client certificate (mutual TLS)");
  flags->String("tls-key", &tls_key, "PEM client key (mutual TLS)");
  flags->String("tls-server-name", &tls_server_name, "name to expect in the server certificate");
  flags->Double("timeout-s", &timeout_s, "deadline of each call, seconds");
}

StatusOr<std::unique_ptr<client::AuditClient>> ConnectionFlags::Connect() const {
  if (tls_cert.empty() != tls_key.empty()) {
    return Status::InvalidArgument("--tls-cert and --tls-key: give both or neither");
  }
  if (!tls_cert.empty() && tls_ca.empty()) {
    return Status::InvalidArgument("--tls-cert: needs --tls-ca");
  }
  if (!(timeout_s > 0)) return Status::InvalidArgument("--timeout-s: must be > 0");
  StatusOr<std::string> token = client::ReadToken(token_file, "--token-file");
  if (!token.ok()) return token.status();
  client::ClientOptions o;
  o.server = server;
  o.token = *token;
  o.token_origin = !token_file.empty() ? "--token-file " + token_file : "$VISA_TOKEN";
  o.token_help = "--token-file FILE or $VISA_TOKEN";
  o.tls_ca_file = tls_ca;
  o.tls_cert_file = tls_cert;
  o.tls_key_file = tls_key;
  o.tls_server_name = tls_server_name;
  o.timeout = std::chrono::milliseconds(static_cast<int64_t>(timeout_s * 1000));
  return client::AuditClient::Connect(o);
}

std::string ConnectionFlags::ServerOrigin() const {
  return (!env_server_.empty() && server == env_server_ ? "$VISA_SERVER " : "--server ") + server;
}

}  // namespace visa::app

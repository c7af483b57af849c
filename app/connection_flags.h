// The connection flags every client subcommand shares (--server, --token-file, --tls-*,
// --timeout-s) and the AuditClient they describe. --server defaults to $VISA_SERVER when it is
// set and not empty, else 127.0.0.1:50051; the token to $VISA_TOKEN.
//
//   ConnectionFlags conn;
//   conn.Register(&flags);
//   if (int rc = flags.ParseOrExit(args); rc >= 0) return rc;
//   StatusOr<std::unique_ptr<AuditClient>> c = conn.Connect();
//
// Thread safety: not thread safe.
#ifndef VISA_APP_CONNECTION_FLAGS_H_
#define VISA_APP_CONNECTION_FLAGS_H_

#include <memory>
#include <string>

#include "cli/flags.h"
#include "client/audit_client.h"

namespace visa::app {

struct ConnectionFlags {
  std::string server = "127.0.0.1:50051";
  std::string token_file;
  std::string tls_ca, tls_cert, tls_key, tls_server_name;
  double timeout_s = 30;

  // Reads $VISA_SERVER (the default of --server) and registers the flags.
  void Register(cli::FlagSet* flags);
  StatusOr<std::unique_ptr<client::AuditClient>> Connect() const;
  // Where the address came from, for messages: "--server HOST:PORT" or "$VISA_SERVER HOST:PORT".
  std::string ServerOrigin() const;

 private:
  std::string env_server_;  // $VISA_SERVER at Register, "" when unset
};

}  // namespace visa::app

#endif  // VISA_APP_CONNECTION_FLAGS_H_

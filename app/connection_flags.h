// The connection flags every client subcommand shares (--server, --token-file, --tls-*,
// --timeout-s) and the AuditClient they describe.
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

  void Register(cli::FlagSet* flags);
  StatusOr<std::unique_ptr<client::AuditClient>> Connect() const;
};

}  // namespace visa::app

#endif  // VISA_APP_CONNECTION_FLAGS_H_

// Bearer-token authorization with three roles. Every RPC of the audit service names the role it
// needs; a caller's token must be known and its role at least that one:
//   reader  GetAudit, BatchGetAudits, ListAudits, GetStats, GetProgress, WatchProgress,
//           MetaService.GetVersion
//   writer  reader + SubmitCrops
//   admin   writer + Pause, Resume, RetryFailed
// (grpc.health.v1 Check and Watch need no token: server/audit_service.h.)
//
//   TokenTable t;
//   VISA_RETURN_IF_ERROR(t.LoadFile("/etc/visa/readers", Role::kReader));
//   Status s = t.Authorize(metadata_value_of("authorization"), Role::kWriter);
//   // UNAUTHENTICATED: no/unknown token; PERMISSION_DENIED: known token, role too low.
//
// Tokens are compared in constant time (every known token is compared, no early exit inside a
// comparison) and never appear in a Status message or a log line.
// Thread safety: Add/LoadFile before serving; Authorize is const and safe from any thread.
#ifndef VISA_SERVER_AUTH_H_
#define VISA_SERVER_AUTH_H_

#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "core/status.h"

namespace visa::server {

enum class Role { kReader = 0, kWriter = 1, kAdmin = 2 };

std::string_view RoleName(Role r);  // "reader", "writer", "admin"
std::optional<Role> RoleFromName(std::string_view name);

// Equal contents, in time that depends only on the lengths.
bool ConstantTimeEquals(std::string_view a, std::string_view b);

class TokenTable {
 public:
  // A token must be 16..512 printable ASCII characters without spaces; a token given twice
  // keeps the higher role. INVALID_ARGUMENT otherwise (the message never shows the token).
  Status Add(std::string token, Role role);
  // One token per line; blank lines and lines starting with '#' are skipped. NOT_FOUND when the
  // file cannot be read, INVALID_ARGUMENT naming the file and line for a bad token.
  Status LoadFile(const std::string& path, Role role);

  // `authorization` is the value of the "authorization" metadata ("Bearer <token>"), or
  // nullopt when absent. On success *caller (when given) names who called, for limits per
  // token: the token's place in the table, or kAnonymousCaller (allow_unauthenticated).
  Status Authorize(std::optional<std::string_view> authorization, Role needed,
                   int* caller = nullptr) const;
  static constexpr int kAnonymousCaller = -1;

  // When set, every caller is admin without a token (a local sandbox only; logged at start).
  void set_allow_unauthenticated(bool v) { allow_unauthenticated_ = v; }
  bool allow_unauthenticated() const { return allow_unauthenticated_; }
  size_t size() const { return entries_.size(); }

 private:
  struct Entry {
    std::string token;
    Role role;
  };
  std::vector<Entry> entries_;
  bool allow_unauthenticated_ = false;
};

}  // namespace visa::server

#endif  // VISA_SERVER_AUTH_H_

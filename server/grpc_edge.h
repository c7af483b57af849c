// Where domain errors become gRPC statuses, and where a call's token is checked: the edge of
// the server (ARCHITECTURE.md: "Domain errors become grpc::Status here, and nowhere else").
//
//   if (Status s = AuthorizeCall(*ctx, tokens, Role::kReader); !s.ok()) {
//     reactor->Finish(ToGrpcStatus(s));
//   }
//
// Thread safety: pure functions.
#ifndef VISA_SERVER_GRPC_EDGE_H_
#define VISA_SERVER_GRPC_EDGE_H_

#include <grpcpp/grpcpp.h>

#include "core/status.h"
#include "server/auth.h"

namespace visa::server {

grpc::Status ToGrpcStatus(const Status& s);
Status FromGrpcStatus(const grpc::Status& s);

// The token in the call's "authorization" metadata against `tokens`, for `needed`; *caller
// (when given) as TokenTable::Authorize sets it.
Status AuthorizeCall(const grpc::ServerContextBase& ctx, const TokenTable& tokens, Role needed,
                     int* caller = nullptr);

// Whether the call's deadline has passed (gRPC cancels such calls; handlers doing long work
// check this between steps).
bool DeadlinePassed(const grpc::ServerContextBase& ctx);

// What every unary handler starts with: the call's token must hold `needed`
// (UNAUTHENTICATED / PERMISSION_DENIED) and its deadline must not have passed
// (DEADLINE_EXCEEDED, naming `rpc`).
Status AdmitCall(const grpc::ServerContextBase& ctx, const TokenTable& tokens, Role needed,
                 std::string_view rpc);

}  // namespace visa::server

#endif  // VISA_SERVER_GRPC_EDGE_H_

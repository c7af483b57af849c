#include "server/grpc_edge.h"

#include <chrono>

namespace visa::server {

grpc::Status ToGrpcStatus(const Status& s) {
  if (s.ok()) return grpc::Status::OK;
  return grpc::Status(static_cast<grpc::StatusCode>(static_cast<int>(s.code())), s.message());
}

Status FromGrpcStatus(const grpc::Status& s) {
  if (s.ok()) return Status::Ok();
  return Status(static_cast<StatusCode>(static_cast<int>(s.error_code())), s.error_message());
}

Status AuthorizeCall(const grpc::ServerContextBase& ctx, const TokenTable& tokens, Role needed,
                     int* caller) {
  const auto& md = ctx.client_metadata();
  auto it = md.find("authorization");
  if (it == md.end()) return tokens.Authorize(std::nullopt, needed, caller);
  return tokens.Authorize(std::string_view(it->second.data(), it->second.size()), needed, caller);
}

bool DeadlinePassed(const grpc::ServerContextBase& ctx) {
  return ctx.deadline() < std::chrono::system_clock::now();
}

Status AdmitCall(const grpc::ServerContextBase& ctx, const TokenTable& tokens, Role needed,
                 std::string_view rpc) {
  VISA_RETURN_IF_ERROR(AuthorizeCall(ctx, tokens, needed));
  if (DeadlinePassed(ctx)) return Status::DeadlineExceeded(std::string(rpc) + ": deadline passed");
  return Status::Ok();
}

}  // namespace visa::server

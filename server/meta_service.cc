#include "server/meta_service.h"

#include "server/grpc_edge.h"
#include "server/version_info.h"

namespace visa::server {

MetaServiceImpl::MetaServiceImpl(const TokenTable* tokens)
    : tokens_(tokens), version_(BuildVersionInfo()) {}

grpc::ServerUnaryReactor* MetaServiceImpl::GetVersion(grpc::CallbackServerContext* ctx,
                                                      const v1::GetVersionRequest* /*req*/,
                                                      v1::GetVersionResponse* resp) {
  grpc::ServerUnaryReactor* r = ctx->DefaultReactor();
  Status s = AdmitCall(*ctx, *tokens_, Role::kReader, "GetVersion");
  if (s.ok()) *resp->mutable_version_info() = version_;
  r->Finish(ToGrpcStatus(s));
  return r;
}

}  // namespace visa::server

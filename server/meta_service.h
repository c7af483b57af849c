// The visa.v1.MetaService handler (proto/visa/v1/version.proto): GetVersion returns what the
// serving binary is made of (server/version_info.h), so a client can tell which build it talks to.
// A reader's token is enough; no token is UNAUTHENTICATED, as for every other RPC.
//
//   MetaServiceImpl meta(&tokens);
//   builder.RegisterService(&meta);
//
// Ownership: borrows the tokens; they must outlive the gRPC server. Thread safety: handlers may
// run concurrently (the reply is built once, at construction).
#ifndef VISA_SERVER_META_SERVICE_H_
#define VISA_SERVER_META_SERVICE_H_

#include "server/auth.h"
#include "visa/v1/version.grpc.pb.h"

namespace visa::server {

class MetaServiceImpl final : public v1::MetaService::CallbackService {
 public:
  explicit MetaServiceImpl(const TokenTable* tokens);

  grpc::ServerUnaryReactor* GetVersion(grpc::CallbackServerContext* ctx,
                                       const v1::GetVersionRequest* req,
                                       v1::GetVersionResponse* resp) override;

 private:
  const TokenTable* const tokens_;
  const v1::VersionInfo version_;
};

}  // namespace visa::server

#endif  // VISA_SERVER_META_SERVICE_H_

// libFuzzer target over the audit service's request handling (server/audit_service.h): the real
// AuditServiceImpl, HealthServiceImpl and MetaServiceImpl on a gRPC server in this process, over
// one real bank (two shards, 64 stored audits) in a temporary directory, called through an
// in-process channel. Each input is one call:
//   byte 0, low 4 bits   the RPC (Rpc below: every AuditService RPC, both health RPCs,
//                        MetaService.GetVersion, and SubmitCrops with the rest sent unparsed)
//   byte 0, bits 4..6    the caller: no token, reader, writer, admin, an unknown token
//   byte 0, bit 7        a full disk during the call: every write of the bank fails with
//                        SQLITE_FULL (storage/power_cut_vfs.h), as on a filled file system
//   the rest             the request message, protobuf wire format (SubmitCrops sends the
//                        crop twice: the second is "already known" or rejected again)
// so the mutations reach intake validation (keys, images, records), the bank's read path
// (get, batch get, list with filters and page tokens, stats) and the admin calls. Beyond "no
// crash, no sanitizer report", it checks, and traps when it does not hold:
//   - no call fails with UNKNOWN or INTERNAL (bad input is INVALID_ARGUMENT / NOT_FOUND ...);
//   - a caller without a token is UNAUTHENTICATED, an unknown token UNAUTHENTICATED, a reader
//     calling SubmitCrops or an admin RPC PERMISSION_DENIED; health answers every caller;
//   - every error has a message, and no message carries a token the request did not spell.
// Seeds: tests/fuzz/corpus/service_request/ (written by make_fuzz_seeds.cc).
#include <grpcpp/grpcpp.h>
#include <grpcpp/impl/rpc_method.h>

#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include "grpc/health/v1/health.grpc.pb.h"
#include "server/audit_service.h"
#include "server/auth.h"
#include "server/meta_service.h"
#include "storage/bank.h"
#include "storage/power_cut_vfs.h"
#include "storage/sample_records.h"
#include "visa/v1/audit_service.grpc.pb.h"
#include "visa/v1/version.grpc.pb.h"

namespace {

void Check(bool ok) {
  if (!ok) __builtin_trap();
}

constexpr const char* kTokens[] = {"", "fuzz-reader-token-1f2e3d4c", "fuzz-writer-token-5a6b7c8d",
                                   "fuzz-admin-token-9e0f1a2b", "fuzz-unknown-token-3c4d5e6f"};

enum Rpc {
  kSubmitCrops,
  kGetProgress,
  kWatchProgress,
  kGetAudit,
  kBatchGetAudits,
  kListAudits,
  kGetStats,
  kPause,
  kResume,
  kRetryFailed,
  kHealthCheck,
  kHealthWatch,
  kGetVersion,
  kSubmitRawBytes,  // SubmitCrops with the body as the message, parsed or not
  kNumRpcs
};

struct Service {
  std::string dir;
  std::unique_ptr<visa::storage::Bank> bank;
  visa::server::TokenTable tokens;
  std::unique_ptr<visa::server::AuditServiceImpl> audit;
  std::unique_ptr<visa::storage::PowerCutVfs> vfs;
  std::unique_ptr<visa::server::HealthServiceImpl> health;
  std::unique_ptr<visa::server::MetaServiceImpl> meta;
  std::unique_ptr<grpc::Server> server;
  std::shared_ptr<grpc::Channel> channel;
  std::unique_ptr<visa::v1::AuditService::Stub> stub;
  std::unique_ptr<grpc::health::v1::Health::Stub> health_stub;
  std::unique_ptr<visa::v1::MetaService::Stub> meta_stub;
};

Service& TheService() {
  static Service* s = [] {
    auto* s = new Service();
    std::string t = (std::filesystem::temp_directory_path() / "visa-fuzz-service-XXXXXX").string();
    if (mkdtemp(t.data()) == nullptr) std::abort();
    s->dir = t;
    // Every bank file goes through it; it passes writes through until SetDiskFull(true).
    s->vfs = std::make_unique<visa::storage::PowerCutVfs>();
    visa::storage::BankOptions o;
    o.create_shards = 2;
    auto bank = visa::storage::Bank::Open(t + "/bank", o);
    if (!bank.ok()) std::abort();
    s->bank = std::move(bank).value();
    std::vector<visa::AuditRecord> audits;
    for (int i = 0; i < 64; ++i) audits.push_back(visa::storage::SampleAudit(7, i));
    if (!s->bank->CommitAudits(audits).ok()) std::abort();
    if (!s->tokens.Add(kTokens[1], visa::server::Role::kReader).ok() ||
        !s->tokens.Add(kTokens[2], visa::server::Role::kWriter).ok() ||
        !s->tokens.Add(kTokens[3], visa::server::Role::kAdmin).ok()) {
      std::abort();
    }
    visa::audit::Limits limits;
    limits.max_message_bytes = 1 << 20;
    limits.max_image_bytes = 256 << 10;
    limits.max_image_pixels = 1024 * 1024;
    limits.max_batch_keys = 64;
    limits.max_page_size = 100;
    // A small cache (64 KiB: some 40 records), so that fuzzed batches also fill and drop it.
    s->audit = std::make_unique<visa::server::AuditServiceImpl>(s->bank.get(), &s->tokens, limits,
                                                                nullptr, 64 << 10);
    s->health = std::make_unique<visa::server::HealthServiceImpl>(s->audit.get());
    s->meta = std::make_unique<visa::server::MetaServiceImpl>(&s->tokens);
    grpc::ServerBuilder b;
    b.SetMaxReceiveMessageSize(static_cast<int>(limits.max_message_bytes));
    b.RegisterService(s->audit.get());
    b.RegisterService(s->health.get());
    b.RegisterService(s->meta.get());
    s->server = b.BuildAndStart();
    if (s->server == nullptr) std::abort();
    s->channel = s->server->InProcessChannel(grpc::ChannelArguments());
    s->stub = visa::v1::AuditService::NewStub(s->channel);
    s->health_stub = grpc::health::v1::Health::NewStub(s->channel);
    s->meta_stub = visa::v1::MetaService::NewStub(s->channel);
    return s;
  }();
  return *s;
}

grpc::Status Unparsed() { return grpc::Status(grpc::StatusCode::CANCELLED, "parse"); }

// Parses the request, then makes the call with it and a response message.
template <typename Req, typename Resp, typename Fn>
grpc::Status With(const std::string& body, Fn call) {
  Req r;
  if (!r.ParseFromString(body)) return Unparsed();
  Resp out;
  return call(r, &out);
}

// Reads a server stream to its end (at most 1000 messages).
template <typename Reader, typename Msg>
grpc::Status Drain(Reader reader, Msg* msg) {
  int n = 0;
  while (reader->Read(msg) && ++n < 1000) {
  }
  return reader->Finish();
}

grpc::Status Call(Service& s, Rpc rpc, const std::string& body, grpc::ClientContext* ctx) {
  namespace v1 = visa::v1;
  namespace health = grpc::health::v1;
  auto* stub = s.stub.get();
  switch (rpc) {
    case kSubmitCrops:
      return With<v1::SubmitCropsRequest, v1::SubmitCropsResponse>(
          body, [&](const v1::SubmitCropsRequest& crop, auto* sum) {
            auto w = stub->SubmitCrops(ctx, sum);
            w->Write(crop);
            w->Write(crop);
            w->WritesDone();
            grpc::Status st = w->Finish();
            if (st.ok()) Check(sum->accepted() + sum->already_known() + sum->rejected() == 2);
            return st;
          });
    case kGetProgress:
      return With<v1::GetProgressRequest, v1::GetProgressResponse>(
          body, [&](const auto& r, auto* out) { return stub->GetProgress(ctx, r, out); });
    case kWatchProgress:
      return With<v1::WatchProgressRequest, v1::WatchProgressResponse>(
          body, [&](const auto& r, auto* out) { return Drain(stub->WatchProgress(ctx, r), out); });
    case kGetAudit:
      return With<v1::GetAuditRequest, v1::GetAuditResponse>(body, [&](const auto& r, auto* out) {
        grpc::Status st = stub->GetAudit(ctx, r, out);
        if (st.ok()) Check(out->record().crop().audit_key() == r.audit_key());
        return st;
      });
    case kBatchGetAudits:
      return With<v1::BatchGetAuditsRequest, v1::BatchGetAuditsResponse>(
          body, [&](const auto& r, auto* out) {
            grpc::Status st = stub->BatchGetAudits(ctx, r, out);
            if (st.ok())
              Check(out->records_size() + out->missing_keys_size() <= r.audit_keys_size());
            return st;
          });
    case kListAudits:
      return With<v1::ListAuditsRequest, v1::ListAuditsResponse>(
          body, [&](const auto& r, auto* out) { return Drain(stub->ListAudits(ctx, r), out); });
    case kGetStats:
      return With<v1::GetStatsRequest, v1::GetStatsResponse>(
          body, [&](const auto& r, auto* out) { return stub->GetStats(ctx, r, out); });
    case kPause:
      return With<v1::PauseRequest, v1::PauseResponse>(
          body, [&](const auto& r, auto* out) { return stub->Pause(ctx, r, out); });
    case kResume:
      return With<v1::ResumeRequest, v1::ResumeResponse>(
          body, [&](const auto& r, auto* out) { return stub->Resume(ctx, r, out); });
    case kRetryFailed:
      return With<v1::RetryFailedRequest, v1::RetryFailedResponse>(
          body, [&](const auto& r, auto* out) { return stub->RetryFailed(ctx, r, out); });
    case kHealthCheck:
      return With<health::HealthCheckRequest, health::HealthCheckResponse>(
          body, [&](const auto& r, auto* out) { return s.health_stub->Check(ctx, r, out); });
    case kHealthWatch:
      return With<health::HealthCheckRequest, health::HealthCheckResponse>(
          body, [&](const auto& r, auto* out) { return Drain(s.health_stub->Watch(ctx, r), out); });
    case kGetVersion:
      return With<v1::GetVersionRequest, v1::GetVersionResponse>(
          body, [&](const auto& r, auto* out) {
            grpc::Status st = s.meta_stub->GetVersion(ctx, r, out);
            if (st.ok())
              Check(!out->version_info().version().empty() &&
                    !out->version_info().git_revision().empty());
            return st;
          });
    case kSubmitRawBytes: {
      // The bytes as they came: a message that is no Crop must end the call with
      // INVALID_ARGUMENT naming it, never OK.
      grpc::ByteBuffer response;
      const grpc::internal::RpcMethod method("/visa.v1.AuditService/SubmitCrops",
                                             grpc::internal::RpcMethod::CLIENT_STREAMING);
      std::unique_ptr<grpc::ClientWriter<grpc::ByteBuffer>> w(
          grpc::internal::ClientWriterFactory<grpc::ByteBuffer>::Create(s.channel.get(), method,
                                                                        ctx, &response));
      grpc::Slice slice(body);
      w->Write(grpc::ByteBuffer(&slice, 1));
      w->WritesDone();
      grpc::Status st = w->Finish();
      v1::SubmitCropsRequest crop;
      if (st.ok()) Check(crop.ParseFromString(body));
      if (st.error_code() == grpc::StatusCode::INVALID_ARGUMENT && !crop.ParseFromString(body)) {
        Check(st.error_message().rfind("crops[0]: not a visa.v1.SubmitCropsRequest message", 0) ==
              0);
      }
      return st;
    }
    case kNumRpcs:
      break;
  }
  return Unparsed();
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size == 0) return 0;
  Service& s = TheService();
  const Rpc rpc = static_cast<Rpc>((data[0] & 0x0f) % kNumRpcs);
  const int caller = ((data[0] >> 4) & 0x07) % 5;
  const std::string body(reinterpret_cast<const char*>(data) + 1, size - 1);

  grpc::ClientContext ctx;
  // The watching streams run until the deadline: keep it short for every call.
  ctx.set_deadline(
      std::chrono::system_clock::now() +
      std::chrono::milliseconds(rpc == kWatchProgress || rpc == kHealthWatch ? 20 : 5000));
  if (caller != 0) ctx.AddMetadata("authorization", std::string("Bearer ") + kTokens[caller]);
  const bool disk_full = (data[0] & 0x80) != 0;
  s.vfs->SetDiskFull(disk_full);
  const grpc::Status st = Call(s, rpc, body, &ctx);
  s.vfs->SetDiskFull(false);
  if (st.error_code() == grpc::StatusCode::CANCELLED && st.error_message() == "parse") return 0;

  Check(st.error_code() != grpc::StatusCode::UNKNOWN);
  Check(st.error_code() != grpc::StatusCode::INTERNAL);
  if (!st.ok()) Check(!st.error_message().empty());
  // A message may echo what the caller sent (a NOT_FOUND names the key asked for, and a key may
  // spell a token), but never a token that is not in the request itself.
  for (int t = 1; t < 5; ++t) {
    if (body.find(kTokens[t]) == std::string::npos)
      Check(st.error_message().find(kTokens[t]) == std::string::npos);
  }
  // Health answers anyone (a readiness probe sends no token); every other RPC needs one.
  const bool health = rpc == kHealthCheck || rpc == kHealthWatch;
  if (health) Check(st.error_code() != grpc::StatusCode::UNAUTHENTICATED);
  if (!health && (caller == 0 || caller == 4)) {
    Check(st.error_code() == grpc::StatusCode::UNAUTHENTICATED);
  }
  const bool needs_writer = rpc == kSubmitCrops || rpc == kSubmitRawBytes || rpc == kPause ||
                            rpc == kResume || rpc == kRetryFailed;
  if (caller == 1 && needs_writer) Check(st.error_code() == grpc::StatusCode::PERMISSION_DENIED);
  return 0;
}

// The SubmitCrops stream of AuditServiceImpl (server/audit_service.h): each crop parsed and
// checked (the image decode on the service's pool), then queued in the bank in batches. A batch
// is queued when it is full (64 crops, the first 4; or limits.max_stream_buffer_bytes), when the
// stream pauses (the client has sent nothing for some 20 ms: queued at the next tick of the
// service's Ticker), and when the stream ends: every crop is in the bank's queue before the
// summary counts it. A stream that sends nothing for limits.submit_idle_timeout_s is closed with
// DEADLINE_EXCEEDED naming the option and what it queued. The slots (limits.max_submit_streams,
// limits.max_submit_streams_per_token) are taken at the start and given back at the end.
//
// Ownership: gRPC holds the reactor until its OnDone, which deletes it; the service must outlive
// it. Thread safety: gRPC's callbacks, the pool's work and the ticks share the reactor's state
// under its mutex (see submit_reactor.cc).
#ifndef VISA_SERVER_SUBMIT_REACTOR_H_
#define VISA_SERVER_SUBMIT_REACTOR_H_

#include <grpcpp/grpcpp.h>
#include <grpcpp/support/byte_buffer.h>

namespace visa::server {

class AuditServiceImpl;

grpc::ServerReadReactor<grpc::ByteBuffer>* NewSubmitReactor(AuditServiceImpl* service,
                                                            grpc::CallbackServerContext* ctx,
                                                            grpc::ByteBuffer* response);

}  // namespace visa::server

#endif  // VISA_SERVER_SUBMIT_REACTOR_H_

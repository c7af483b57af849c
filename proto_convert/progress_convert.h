// The workers' live figures (core/work_progress.h) into visa.v1.Progress, GetProgress' and
// WatchProgress' answer: the one mapping, used by the server beside the bank's counts.
//
//   v1::Progress p;                  // pending, leased, done, ... set from the bank
//   ToProto(work->Progress(remaining), &p);
//
// Sets rate_per_s, eta_s, paused, draining, storage_error and answers_held, and appends one
// EndpointFigures per endpoint; the bank's counts in `out` are left as they are.
//
// Thread safety: pure functions.
#ifndef VISA_PROTO_CONVERT_PROGRESS_CONVERT_H_
#define VISA_PROTO_CONVERT_PROGRESS_CONVERT_H_

#include "core/work_progress.h"
#include "visa/v1/audit_service.pb.h"

namespace visa::proto_convert {

void ToProto(const WorkProgress& in, v1::Progress* out);

}  // namespace visa::proto_convert

#endif  // VISA_PROTO_CONVERT_PROGRESS_CONVERT_H_

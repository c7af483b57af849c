// What the query side of the server asks of the workers: pause and resume them, wake them when
// crops arrive, and fill the live figures of a progress report. Implemented by the worker loop
// (server/audit_worker.h); the service works without one (a read-only server).
//
// Thread safety: implementations are safe to call from any thread.
#ifndef VISA_SERVER_WORK_CONTROL_H_
#define VISA_SERVER_WORK_CONTROL_H_

#include <string>

#include "visa/v1/audit_service.pb.h"

namespace visa::server {

class WorkControl {
 public:
  virtual ~WorkControl() = default;
  // Paused workers take no new leases; work in flight finishes.
  virtual void SetPaused(bool paused) = 0;
  virtual bool paused() const = 0;
  // New crops were queued (or failed ones re-queued): look for work now.
  virtual void Wake() = 0;
  // Rate, ETA, paused, draining and the per-endpoint figures (the counts are filled by the
  // caller from the bank; `remaining` is pending + leased).
  virtual void FillProgress(int64_t remaining, v1::Progress* p) const = 0;
  // Why the workers cannot audit now, or "" when they can (e.g. no VLM endpoint answers).
  virtual std::string Blocked() const = 0;
  // Why the bank refuses the workers' writes right now (a full disk, an I/O error); "" while
  // writes succeed.
  virtual std::string storage_error() const { return ""; }
};

}  // namespace visa::server

#endif  // VISA_SERVER_WORK_CONTROL_H_

// What the query side of the server asks of the workers: pause and resume them, wake them when
// crops arrive, and give the live figures of a progress report (core/work_progress.h). Implemented
// by the worker loop (audit/audit_worker.h); the service works without one (a read-only server).
//
// Thread safety: implementations are safe to call from any thread.
#ifndef VISA_AUDIT_WORK_CONTROL_H_
#define VISA_AUDIT_WORK_CONTROL_H_

#include <string>

#include "core/work_progress.h"

namespace visa::audit {

class WorkControl {
 public:
  virtual ~WorkControl() = default;
  // Paused workers take no new leases; work in flight finishes.
  virtual void SetPaused(bool paused) = 0;
  virtual bool paused() const = 0;
  // New crops were queued (or failed ones re-queued): look for work now.
  virtual void Wake() = 0;
  // Rate, ETA, paused, draining and the per-endpoint figures (the counts come from the bank,
  // by the caller; `remaining` is pending + leased, for the ETA).
  virtual WorkProgress Progress(int64_t remaining) const = 0;
  // Why the workers cannot audit now, or "" when they can (e.g. no VLM endpoint answers).
  virtual std::string Blocked() const = 0;
  // Why the bank refuses the workers' writes right now (a full disk, an I/O error); "" while
  // writes succeed.
  virtual std::string storage_error() const { return ""; }
};

}  // namespace visa::audit

#endif  // VISA_AUDIT_WORK_CONTROL_H_

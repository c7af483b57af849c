// What a long job (export, import, merge, check, extract, track, eval, forecast, the audit
// pipeline's wait and its manifest enqueuer) is given by whoever runs it: where its progress
// goes and whether it has been asked to stop, in one object. The job calls SetTotal/Set/Add
// as work is done and polls StopRequested at its safe points (between records, batches,
// shards, images or frames: each says which in its header); when asked, it ends there with
// what is done kept, and says so (a result field `interrupted`, or CANCELLED).
//
// The command line's implementation is cli::Progress (cli/progress_bar.h: the bar, and the
// SIGINT/SIGTERM flag of cli/interrupt.h as the stop request); tests count
// (tests/tooling/counting_job.h). nullptr means nobody watches and nothing stops.
//
// An example that exists, storage::CheckBank (storage/bank_check.cc), abridged:
//
//   if (options.job) options.job->SetTotal(report.shards);
//   for (uint32_t i = 0; i < report.shards; ++i) {
//     if (StopRequested(options.job)) return Status::Cancelled("interrupted after ...");
//     ...check shard i...;
//     if (options.job) options.job->Set(i + 1);
//   }
//
// and its caller, `visa check` (app/bank_commands.cc):
//
//   cli::Progress progress("check", (*bank)->shard_count());
//   co.job = &progress;
//   StatusOr<storage::BankCheckReport> r = storage::CheckBank(**bank, co);
//
// Ownership: the caller owns the JobControl; a job borrows it for the call (an object such as
// audit::ManifestEnqueuer, for its own lifetime) and never deletes it.
// Thread safety: implementations must be safe from several threads at once (extract's
// workers call Add and StopRequested concurrently); a stop request, once true, stays true.
#ifndef VISA_CORE_JOB_CONTROL_H_
#define VISA_CORE_JOB_CONTROL_H_

#include <cstdint>

namespace visa {

class JobControl {
 public:
  virtual ~JobControl() = default;
  virtual void SetTotal(int64_t total) = 0;  // 0: unknown
  virtual void Set(int64_t done) = 0;        // done so far, absolute
  virtual void Add(int64_t n) = 0;           // n more done
  // True once the job should end at its next safe point.
  virtual bool StopRequested() const = 0;
};

// `job`'s stop request; false for nullptr (nothing stops).
inline bool StopRequested(const JobControl* job) { return job != nullptr && job->StopRequested(); }

}  // namespace visa

#endif  // VISA_CORE_JOB_CONTROL_H_

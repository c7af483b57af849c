// How a library reports the progress of a long job without knowing who shows it: the job
// calls these as work is done; the command line's bar (cli::Progress) implements it, tests
// count, and nullptr means nobody is watching.
//
//   Status Export(const Bank& bank, ProgressSink* progress) {
//     if (progress) progress->SetTotal(n);
//     for (...) { ...; if (progress) progress->Add(1); }
//   }
//
// Implementations must be thread safe: a job may call Add from several threads.
#ifndef VISA_CORE_PROGRESS_SINK_H_
#define VISA_CORE_PROGRESS_SINK_H_

#include <cstdint>

namespace visa {

class ProgressSink {
 public:
  virtual ~ProgressSink() = default;
  virtual void SetTotal(int64_t total) = 0;  // 0: unknown
  virtual void Set(int64_t done) = 0;        // done so far, absolute
  virtual void Add(int64_t n) = 0;           // n more done
};

}  // namespace visa

#endif  // VISA_CORE_PROGRESS_SINK_H_

// The command line's JobControl (core/job_control.h): a progress display for long commands
// (a bar with count, rate and ETA on a terminal, plain periodic lines ("export: 1200/5000
// (24.0%) 310.2/s ETA 12s") when stderr is not a terminal) whose stop request is the
// SIGINT/SIGTERM flag of cli/interrupt.h (InterruptRequested). The command installs the
// handlers (InstallInterruptHandlers) and hands the bar to the library:
//
//   cli::InstallInterruptHandlers();
//   cli::Progress progress("export", total);  // total 0 = unknown
//   o.job = &progress;                        // storage::ExportOptions
//   StatusOr<int64_t> n = storage::ExportJsonl(bank, out, o);
//   progress.Finish();                        // final line: totals, time taken, overall rate
//
// Progress(kQuiet) draws nothing: only the stop request (a server waiting for its signal).
// Writes to stderr only. Thread safe: Add, Set and StopRequested may be called from several
// threads. The command owns it; a library borrows it for the call.
#ifndef VISA_CLI_PROGRESS_BAR_H_
#define VISA_CLI_PROGRESS_BAR_H_

#include <atomic>
#include <chrono>
#include <cstdint>
#include <string>

#include "core/job_control.h"
#include "core/mutex.h"

namespace visa::cli {

class Progress : public JobControl {
 public:
  // `start` is what was already done before this run (resume): it counts toward the bar but
  // not toward the rate.
  Progress(std::string label, int64_t total, int64_t start = 0);
  struct Quiet {};
  static constexpr Quiet kQuiet{};
  // No display at all (nothing is printed, Finish included): the stop request alone.
  explicit Progress(Quiet);
  ~Progress();
  Progress(const Progress&) = delete;
  Progress& operator=(const Progress&) = delete;

  void Add(int64_t n) override;
  void Set(int64_t done) override;
  void SetTotal(int64_t total) override;
  // cli::InterruptRequested(): a first SIGINT or SIGTERM since InstallInterruptHandlers.
  bool StopRequested() const override;
  void Finish() VISA_EXCLUDES(mu_);

  // For tests: the line that would be printed for these figures.
  static std::string Format(const std::string& label, int64_t done, int64_t total,
                            double rate_per_s, bool tty);
  // The last line, at Finish: the overall rate of what this run did and how long it took, no
  // ETA ("export: 5000/5000 (100.0%) in 16s, 312.5/s"); `new_items` 0 says nothing was left.
  static std::string FormatFinished(const std::string& label, int64_t done, int64_t total,
                                    int64_t new_items, double elapsed_s, bool tty);

 private:
  void MaybeDraw(bool force) VISA_EXCLUDES(mu_);

  const std::string label_;
  std::atomic<int64_t> total_;
  std::atomic<int64_t> done_;
  const int64_t start_;
  const bool tty_;
  const bool quiet_ = false;
  const std::chrono::steady_clock::time_point began_;
  Mutex mu_;
  std::chrono::steady_clock::time_point last_draw_ VISA_GUARDED_BY(mu_);
  bool finished_ VISA_GUARDED_BY(mu_) = false;
};

}  // namespace visa::cli

#endif  // VISA_CLI_PROGRESS_BAR_H_

// The worker loop of `visa serve`: leases as many pending crops as the VLM client has free
// capacity for, submits them, canonicalizes each answer (core/canonicalize.h) and commits the
// audit together with the crop's done state (one bank transaction per shard and batch).
//
//   AuditWorker w(bank, vlm, options);
//   w.Start();
//   ... SIGTERM:
//   w.Drain(std::chrono::seconds(30));   // no new leases; in-flight work finished or released
//
// Outcomes per crop:
//   answer (any content)            -> audit committed (valid / repaired / invalid), crop done
//   answer over the client's max_response_bytes -> invalid, error saying so, raw_response the
//                                      first 4 KiB of the body; crop done
//   permanent endpoint failure      -> crop failed, with a record of status failed holding
//                                      the endpoint's reason (Bank::MarkFailed)
//   retryable failure, attempts left -> lease released: the crop is pending again
//   retryable failure, the crop's attempts (leases) reached options.max_leases -> failed
//                                      likewise ("gave up after N leases: ...")
//   cancelled by Drain              -> lease released (runs again after a restart)
// After a crash (SIGKILL), leases not committed expire (the bank returns them to pending when
// it is opened); a crop that is done is never leased, so never sent again.
//
// Thread safety: every public method is safe from any thread. Ownership: borrows the bank and
// the VLM client, which must outlive the worker; Drain (or the destructor) must run before
// the VLM client is destroyed.
#ifndef VISA_SERVER_AUDIT_WORKER_H_
#define VISA_SERVER_AUDIT_WORKER_H_

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <deque>
#include <map>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "core/canonicalize.h"
#include "server/vlm/vlm_client.h"
#include "server/work_control.h"
#include "storage/bank.h"

namespace visa::server {

struct WorkerOptions {
  std::chrono::milliseconds lease{300000};  // how long a leased crop stays ours
  int lease_batch = 256;                    // most crops leased per step
  int max_leases = 3;  // retryable failures: leases of a crop before it is failed
  std::string prompt;  // the prompt text (core/prompt.h)
  std::string prompt_version;
  CanonicalizeOptions canonicalize;
  bool start_paused = false;
};

// Counters since start (progress reports, tests).
struct WorkerCounts {
  int64_t submitted = 0, committed = 0, failed = 0, released = 0;
};

class AuditWorker final : public WorkControl {
 public:
  AuditWorker(storage::Bank* bank, vlm::VlmClient* vlm, WorkerOptions options);
  ~AuditWorker() override;  // Drain(0) when still running
  AuditWorker(const AuditWorker&) = delete;
  AuditWorker& operator=(const AuditWorker&) = delete;

  void Start();
  // Stops leasing; waits up to `deadline` for the requests in flight; cancels the rest (their
  // leases are released); commits what came back. Returns when the loop has ended. Idempotent.
  void Drain(std::chrono::milliseconds deadline);

  void SetPaused(bool paused) override;
  bool paused() const override { return paused_; }
  void Wake() override;
  void FillProgress(int64_t remaining, v1::Progress* p) const override;
  std::string Blocked() const override;

  WorkerCounts counts() const;
  // The last bank error the loop met ("" when none); the loop retries after a pause.
  std::string last_error() const;

 private:
  struct InFlight {
    CropRecord crop;
    int attempts = 0;
    int64_t created_unix_ms = 0;
  };
  struct Done {
    InFlight item;
    vlm::VlmResult result;
  };

  void Loop();
  int LeaseAndSubmit();  // returns how many were submitted
  void HandleResults(std::deque<Done> results);
  void NoteRate(int64_t committed);

  storage::Bank* const bank_;
  vlm::VlmClient* const vlm_;
  const WorkerOptions options_;

  std::atomic<bool> paused_{false};
  std::atomic<bool> draining_{false};

  mutable std::mutex mu_;
  std::condition_variable cv_;
  std::deque<Done> results_;  // guarded by mu_; filled by the VLM client's done callbacks
  bool wake_ = false;         // guarded by mu_
  bool stop_ = false;         // guarded by mu_
  std::map<std::string, InFlight> in_flight_;  // guarded by mu_
  WorkerCounts counts_;                        // guarded by mu_
  std::string last_error_;                     // guarded by mu_
  // (steady time, committed) samples for the rate, one per ~second; guarded by mu_.
  std::deque<std::pair<std::chrono::steady_clock::time_point, int64_t>> rate_samples_;

  bool blocked_logged_ = false;  // loop thread only: the last Blocked() state logged

  std::thread thread_;
  std::atomic<bool> started_{false};
  std::atomic<bool> joined_{false};
};

}  // namespace visa::server

#endif  // VISA_SERVER_AUDIT_WORKER_H_

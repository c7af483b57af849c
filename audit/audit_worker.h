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
//   a file-backed crop whose file is missing or changed (WorkerOptions::read_image)
//                                   -> crop failed with that reason, never sent
//   the crop was replaced while leased (SubmitCrops with replace: another image under its key)
//                                   -> the answer is stale: dropped, counted (stale_answers) and
//                                      logged (worker.stale_answer); the commit is fenced by the
//                                      lease (Bank::CommitLeased), so the bank keeps the new
//                                      image queued, which is leased and sent in its turn
//   the bank refuses the write (disk full, I/O error: not the crop's fault)
//                                   -> the answer (or failure, or release) is held in memory
//                                      and written again, first after options.storage_retry,
//                                      doubling up to storage_retry_max, until it succeeds;
//                                      meanwhile nothing new is leased, storage_error() says
//                                      why (progress, health "visa.bank.writes", the log:
//                                      worker.storage_down / worker.storage_recovered). What
//                                      is still held when Drain ends goes back to pending
//                                      without counting its lease, when the bank allows.
// Leases past their expiry that this worker does not hold (in flight or held) return to
// pending every options.expire_every while it runs. After a crash (SIGKILL), leases not
// committed expire (`visa serve` releases them all at start); a crop that is done is never
// leased, so never sent again.
//
// Thread safety: every public method is safe from any thread. Ownership: borrows the bank and
// the VLM client, which must outlive the worker; Drain (or the destructor) must run before
// the VLM client is destroyed.
#ifndef VISA_AUDIT_AUDIT_WORKER_H_
#define VISA_AUDIT_AUDIT_WORKER_H_

#include <atomic>
#include <chrono>
#include <deque>
#include <functional>
#include <map>
#include <string>
#include <thread>
#include <vector>

#include "audit/work_control.h"
#include "core/canonicalize.h"
#include "core/mutex.h"
#include "storage/bank.h"
#include "vlm/vlm_client.h"

namespace visa::audit {

struct WorkerOptions {
  std::chrono::milliseconds lease{300000};  // how long a leased crop stays ours
  int lease_batch = 256;                    // most crops leased per step
  int max_leases = 3;  // retryable failures: leases of a crop before it is failed
  std::string prompt;  // the prompt text (core/prompt.h)
  std::string prompt_version;
  CanonicalizeOptions canonicalize;
  // Crops with more pixels than this are resized before they are sent (audit/crop_resize.h);
  // 0 = sent as stored.
  int64_t max_crop_pixels = 0;
  // The bytes of a file-backed crop (leased with none: storage::CropToEnqueue::store_image
  // false), read when it is sent; an error fails that crop with its message. Unset: such a
  // crop fails saying that only `visa audit` with its manifest can send it.
  std::function<StatusOr<std::string>(const CropRecord&)> read_image;
  // A budget: at most this many audits committed by this worker (0 = none). Crops are leased
  // only while committed + in hand stays within it; budget_spent() says when it is reached.
  int64_t max_commits = 0;
  bool start_paused = false;
  // Between sweeps of expired leases; 0 = lease / 4, within [250 ms, 10 s].
  std::chrono::milliseconds expire_every{0};
  // While the bank refuses writes: the first retry after storage_retry, then doubling.
  std::chrono::milliseconds storage_retry{250};
  std::chrono::milliseconds storage_retry_max{5000};
};

// Counters since start (progress reports, tests).
struct WorkerCounts {
  int64_t submitted = 0, committed = 0, failed = 0, released = 0;
  int64_t held = 0;            // writes waiting for the bank to accept them (now)
  int64_t storage_faults = 0;  // bank writes refused for the bank's sake (disk full, I/O)
  int64_t expired = 0;         // leases returned by the sweeps
  int64_t stale_answers = 0;   // answers dropped: their crop was replaced while leased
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
  void Drain(std::chrono::milliseconds deadline) VISA_EXCLUDES(mu_);

  void SetPaused(bool paused) override;
  bool paused() const override { return paused_; }
  void Wake() override VISA_EXCLUDES(mu_);
  WorkProgress Progress(int64_t remaining) const override VISA_EXCLUDES(mu_);
  std::string Blocked() const override;

  std::string storage_error() const override VISA_EXCLUDES(mu_);
  WorkerCounts counts() const VISA_EXCLUDES(mu_);
  // With options.max_commits: whether that many audits are committed.
  bool budget_spent() const VISA_EXCLUDES(mu_);
  // The last bank error the loop met ("" when none); the loop retries after a pause.
  std::string last_error() const VISA_EXCLUDES(mu_);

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

  // A bank write refused for the bank's sake, kept to be written again (loop thread only).
  struct HeldWrite {
    enum class Kind { kCommit, kFail, kRelease } kind;
    AuditRecord record;  // the audit (kCommit), the failure (kFail); the key for kRelease
    std::string error;   // kRelease: the reason recorded
  };

  // Whether a bank write failed for the bank's sake (a full disk, an I/O error, a damaged
  // file, another writer holding it) rather than the record's or the crop's state.
  static bool IsStorageFault(const Status& s);
  void Loop() VISA_EXCLUDES(mu_);
  int LeaseAndSubmit() VISA_EXCLUDES(mu_);  // returns how many were submitted
  void HandleResults(std::deque<Done> results) VISA_EXCLUDES(mu_);
  // Fails a leased crop that cannot be sent (its file-backed bytes are unreadable).
  void FailUnsent(const storage::LeasedCrop& c, const std::string& why) VISA_EXCLUDES(mu_);
  // Writes w. Returns a commit's status as is (*stale, when given, says whether the commit was
  // dropped by the lease's fence); for a failure or release, a storage fault, or OK (also when
  // the crop's state moved meanwhile, which is logged: nothing to retry).
  Status Write(const HeldWrite& w, bool* stale = nullptr);
  // Commits answers through the lease's fence; the stale ones are counted and logged. Returns
  // how many were stored, or the bank's error (nothing stored).
  StatusOr<int64_t> CommitFenced(const std::vector<AuditRecord>& commits) VISA_EXCLUDES(mu_);
  // Sends leased crops to the VLM client; returns how many were submitted.
  int SubmitLeased(std::vector<storage::LeasedCrop> leased) VISA_EXCLUDES(mu_);
  void Hold(HeldWrite w, const Status& why) VISA_EXCLUDES(mu_);
  void RetryHeld() VISA_EXCLUDES(mu_);
  void NoteStorageFault(const Status& s) VISA_EXCLUDES(mu_);
  void NoteStorageOk() VISA_EXCLUDES(mu_);
  void SweepExpiredLeases() VISA_EXCLUDES(mu_);
  bool StorageDown() const VISA_EXCLUDES(mu_);
  void NoteRate(int64_t committed) VISA_REQUIRES(mu_);

  storage::Bank* const bank_;
  vlm::VlmClient* const vlm_;
  const WorkerOptions options_;

  std::atomic<bool> paused_{false};
  std::atomic<bool> draining_{false};

  mutable Mutex mu_;
  CondVar cv_;
  // Filled by the VLM client's done callbacks.
  std::deque<Done> results_ VISA_GUARDED_BY(mu_);
  bool wake_ VISA_GUARDED_BY(mu_) = false;
  bool stop_ VISA_GUARDED_BY(mu_) = false;
  std::map<std::string, InFlight> in_flight_ VISA_GUARDED_BY(mu_);
  WorkerCounts counts_ VISA_GUARDED_BY(mu_);
  std::string last_error_ VISA_GUARDED_BY(mu_);
  // (steady time, committed) samples for the rate, one per ~second.
  std::deque<std::pair<std::chrono::steady_clock::time_point, int64_t>> rate_samples_
      VISA_GUARDED_BY(mu_);

  bool blocked_logged_ = false;  // loop thread only: the last Blocked() state logged
  // Loop thread only.
  std::vector<HeldWrite> held_;
  // Crops leased while an earlier lease of their key (another image: the crop was replaced) is
  // still in flight; submitted once that answer is back (one request per key at a time).
  std::vector<storage::LeasedCrop> deferred_;
  int64_t handling_ = 0;  // answers taken from results_ and not yet written
  std::chrono::milliseconds retry_delay_{0};
  std::chrono::steady_clock::time_point next_retry_{}, next_sweep_{};
  std::string storage_error_ VISA_GUARDED_BY(mu_);

  std::thread thread_;
  std::atomic<bool> started_{false};
  std::atomic<bool> joined_{false};
};

}  // namespace visa::audit

#endif  // VISA_AUDIT_AUDIT_WORKER_H_

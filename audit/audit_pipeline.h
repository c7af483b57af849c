// The wiring `visa serve` and `visa audit` share, in one place: lock the bank directory
// (audit/bank_lock.h), open the bank, release the leases a dead process left, fill the queue
// (audit: from its manifest), create the VLM client, begin the run, run the worker
// (audit/audit_worker.h), drain it and end the run with its counts. The commands keep their
// flags, their progress display and their interrupt handling: both reach the pipeline as one
// core/job_control.h (the bar of cli/progress_bar.h), whose stop request the pipeline polls.
//
//   PipelineOptions o;  // bank dir and options, the VLM client's, the worker's, the run's
//   StatusOr<std::unique_ptr<AuditPipeline>> p = AuditPipeline::Open(std::move(o), &step);
//   (*p)->Start();                                   // begin the run, start the worker
//   (*p)->Wait(&bar, /*until_idle=*/true);  // bar: a cli::Progress
//   (*p)->Finish(std::chrono::seconds(30), std::chrono::seconds(5));  // drain, end the run
//
// Order of Open: with VlmCheck::kBeforeBank (serve) the VLM endpoints are checked first, so a
// wrong URL stops before the bank is touched; with kAfterFill (audit) the manifest is read
// first (its errors need no VLM) and a bank that this Open created is removed again when the
// fill or the VLM check fails, rather than left behind looking like a bank to resume. A
// read-only bank takes no lock and releases no lease. Without VLM options there is no worker
// and no run: the bank is served as it is.
//
// The run's "enqueued" count is the crops the run added to the queue: the bank's crops at
// Finish minus those at Open, before the fill (the lock keeps every other writer out; the
// service deletes no crop). A rerun that queues nothing new records 0.
//
// Errors: Open names the failed step (*failed_step) and wraps the cause with the option's
// name (options.bank_name, options.vlm_name); NOT_FOUND from step kBank means no bank there
// and none to create. Ownership: owns the lock, the bank, the VLM client and the worker;
// destroying the pipeline drains what Finish did not (Drain(0)). Thread safety: one thread
// drives it; bank() and work() may be handed to the gRPC server for the pipeline's life.
#ifndef VISA_AUDIT_AUDIT_PIPELINE_H_
#define VISA_AUDIT_AUDIT_PIPELINE_H_

#include <chrono>
#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>

#include "audit/audit_worker.h"
#include "audit/bank_lock.h"
#include "audit/work_control.h"
#include "core/job_control.h"
#include "core/status.h"
#include "storage/bank.h"
#include "vlm/vlm_client.h"

namespace visa::audit {

enum class VlmCheck { kBeforeBank, kAfterFill };

struct PipelineOptions {
  std::string bank_dir;
  storage::BankOptions bank;       // read_only: no lock, no lease released, no worker writes
  std::string bank_name = "bank";  // how messages name the bank option ("--bank", "bank.dir")
  // Runs after the bank is open and its orphan leases released: queues the crops to audit.
  std::function<Status(storage::Bank*)> fill;
  // None: no worker and no run (a server that only queues and serves).
  std::optional<vlm::VlmClientOptions> vlm;
  std::string vlm_name = "vlm";  // how messages name the endpoints option
  VlmCheck vlm_check = VlmCheck::kBeforeBank;
  WorkerOptions worker;
  storage::RunInfo run;  // model, endpoint, prompt version (BeginRun fills the rest)
  // Set on a writable bank after its orphan leases are released, before the fill
  // (Bank::SetReauditPolicy: the bank is reconciled with it). Off by default.
  storage::ReauditPolicy reaudit;
  // Start fails, starting nothing, when the run cannot be recorded; otherwise the worker starts
  // anyway and the run goes unrecorded (a server keeps serving through a full disk).
  bool run_record_required = false;
};

class AuditPipeline {
 public:
  enum class Step { kNone, kVlm, kLock, kBank, kLeases, kFill, kReaudit };

  static StatusOr<std::unique_ptr<AuditPipeline>> Open(PipelineOptions options,
                                                       Step* failed_step = nullptr);
  ~AuditPipeline();
  AuditPipeline(const AuditPipeline&) = delete;
  AuditPipeline& operator=(const AuditPipeline&) = delete;

  storage::Bank* bank() const { return bank_.get(); }
  WorkControl* work() const { return worker_.get(); }  // nullptr without a VLM client
  int64_t orphan_leases_released() const { return orphans_; }
  int64_t open_ms() const { return open_ms_; }  // how long the bank took to open

  // Begins the run (in every shard) and starts the worker; nothing without a VLM client.
  // Returns BeginRun's status (see run_record_required).
  Status Start();

  // Returns once `job` asks to stop (polled every 20 ms; returns true) or, with until_idle,
  // once no crop is pending or leased (returns false: asked of the bank every 200 ms, and at
  // once when the worker has finished as many crops as were waiting at Start) or the worker's
  // budget (WorkerOptions::max_commits) is spent (returns false). With until_idle it reports
  // the bank's done + failed crops to `job` at each ask, with the total as it grows; without
  // (a server waiting for its signal) it reports nothing and asks the bank nothing. `job`
  // (not owned) nullptr: nothing stops the wait (without until_idle it never returns).
  bool Wait(JobControl* job, bool until_idle);

  // Drains the worker within `drain`, shuts the VLM client down within `vlm_grace` (0: later,
  // at destruction, cancelling what is left), and ends the run with its counts. Once.
  void Finish(std::chrono::milliseconds drain, std::chrono::milliseconds vlm_grace);

  // The worker's counters (zero without one).
  WorkerCounts counts() const;
  // The crops this run added to the queue so far (see above).
  int64_t enqueued() const;

 private:
  explicit AuditPipeline(PipelineOptions options) : options_(std::move(options)) {}

  PipelineOptions options_;
  std::unique_ptr<BankLock> lock_;
  std::unique_ptr<storage::Bank> bank_;
  std::unique_ptr<vlm::VlmClient> vlm_;
  std::unique_ptr<AuditWorker> worker_;
  int64_t orphans_ = 0, open_ms_ = 0;
  int64_t crops_at_open_ = 0;
  int64_t waiting_at_start_ = 0;  // pending + leased when the worker started
  std::string run_id_;            // "" while no run is recorded
  bool finished_ = false;
};

}  // namespace visa::audit

#endif  // VISA_AUDIT_AUDIT_PIPELINE_H_

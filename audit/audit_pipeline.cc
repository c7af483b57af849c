#include "audit/audit_pipeline.h"

#include <algorithm>
#include <filesystem>
#include <thread>

namespace visa::audit {

StatusOr<std::unique_ptr<AuditPipeline>> AuditPipeline::Open(PipelineOptions options,
                                                             Step* failed_step) {
  Step ignored;
  Step& step = failed_step ? *failed_step : ignored;
  step = Step::kNone;
  std::unique_ptr<AuditPipeline> p(new AuditPipeline(std::move(options)));
  PipelineOptions& o = p->options_;
  const std::string bank_context = o.bank_name + " " + o.bank_dir;
  const auto fail = [&step](Step at, Status s) {
    step = at;
    return s;
  };
  const auto create_vlm = [&]() -> Status {
    if (!o.vlm) return Status::Ok();
    StatusOr<std::unique_ptr<vlm::VlmClient>> c = vlm::VlmClient::Create(*o.vlm);
    if (!c.ok()) return c.status().WithContext(o.vlm_name);
    p->vlm_ = std::move(c).value();
    return Status::Ok();
  };
  if (o.vlm_check == VlmCheck::kBeforeBank) {
    if (Status s = create_vlm(); !s.ok()) return fail(Step::kVlm, s);
  }

  std::error_code ec;
  const bool existed = std::filesystem::exists(o.bank_dir, ec);
  // A writer holds the bank's lock for its life; a read-only bank takes none.
  if (!o.bank.read_only) {
    StatusOr<std::unique_ptr<BankLock>> l = BankLock::Acquire(o.bank_dir, o.bank.create_shards > 0);
    if (!l.ok()) return fail(Step::kLock, l.status().WithContext(bank_context));
    p->lock_ = std::move(l).value();
  }
  const auto open_started = std::chrono::steady_clock::now();
  StatusOr<std::unique_ptr<storage::Bank>> bank = storage::Bank::Open(o.bank_dir, o.bank);
  if (!bank.ok()) return fail(Step::kBank, bank.status().WithContext(bank_context));
  p->bank_ = std::move(bank).value();
  p->open_ms_ = std::chrono::duration_cast<std::chrono::milliseconds>(
                    std::chrono::steady_clock::now() - open_started)
                    .count();
  // We hold the bank's lock: any lease in it belongs to a process that died (SIGKILL, power
  // loss); it runs again now, not at expiry.
  if (!o.bank.read_only) {
    StatusOr<int64_t> released = p->bank_->ReleaseAllLeases();
    if (!released.ok()) return fail(Step::kLeases, released.status().WithContext(bank_context));
    p->orphans_ = *released;
    // Views held or released as this run's policy says, whatever an earlier run's said.
    if (Status s = p->bank_->SetReauditPolicy(o.reaudit); !s.ok()) {
      return fail(Step::kReaudit, s.WithContext(bank_context));
    }
  }
  if (StatusOr<storage::StateCounts> c = p->bank_->CountsByState(); c.ok()) {
    p->crops_at_open_ = c->total();
  }

  // A bank this Open created holds only the queue it just filled: when the run cannot go on
  // (a bad manifest, an unreachable VLM), it is removed.
  const auto discard_new_bank = [&] {
    if (existed) return;
    p->bank_.reset();
    p->lock_.reset();
    std::filesystem::remove_all(o.bank_dir, ec);
  };
  if (o.fill) {
    if (Status s = o.fill(p->bank_.get()); !s.ok()) {
      discard_new_bank();
      return fail(Step::kFill, s);
    }
  }
  if (o.vlm_check == VlmCheck::kAfterFill) {
    if (Status s = create_vlm(); !s.ok()) {
      discard_new_bank();
      return fail(Step::kVlm, s);
    }
  }
  if (p->vlm_) p->worker_ = std::make_unique<AuditWorker>(p->bank_.get(), p->vlm_.get(), o.worker);
  return p;
}

AuditPipeline::~AuditPipeline() {
  worker_.reset();  // Drain(0) when still running
  vlm_.reset();
}

Status AuditPipeline::Start() {
  if (!worker_) return Status::Ok();
  if (StatusOr<storage::StateCounts> c = bank_->CountsByState(); c.ok()) {
    waiting_at_start_ = c->pending + c->leased;
  }
  StatusOr<std::string> id = bank_->BeginRun(options_.run);
  if (id.ok()) run_id_ = *id;
  if (!id.ok() && options_.run_record_required) return id.status();
  worker_->Start();
  return id.status();
}

bool AuditPipeline::Wait(JobControl* job, bool until_idle) {
  // The bank is asked every 200 ms, and as soon as the worker has finished as many crops as
  // were waiting at Start: a run then ends within a tick of its last commit, not 200 ms.
  constexpr auto kTick = std::chrono::milliseconds(20);
  constexpr auto kAskEvery = std::chrono::milliseconds(200);
  auto asked = std::chrono::steady_clock::now();
  while (true) {
    std::this_thread::sleep_for(kTick);
    const bool stopping = StopRequested(job);
    if (until_idle && worker_ && worker_->budget_spent()) {
      if (job) {
        if (StatusOr<storage::StateCounts> c = bank_->CountsByState(); c.ok()) {
          job->SetTotal(c->total());
          job->Set(c->done + c->failed);
        }
      }
      return false;
    }
    if (until_idle) {
      const WorkerCounts wc = counts();
      const auto now = std::chrono::steady_clock::now();
      const bool caught_up = until_idle && wc.committed + wc.failed >= waiting_at_start_;
      if (stopping || caught_up || now - asked >= kAskEvery) {
        asked = now;
        if (StatusOr<storage::StateCounts> c = bank_->CountsByState(); c.ok()) {
          if (job) {
            job->SetTotal(c->total() - c->held);  // held views wait for no one
            job->Set(c->done + c->failed);
          }
          if (until_idle && c->pending + c->leased == 0) return false;
        }
      }
    }
    if (stopping) return true;
  }
}

void AuditPipeline::Finish(std::chrono::milliseconds drain, std::chrono::milliseconds vlm_grace) {
  if (finished_ || !worker_) return;
  finished_ = true;
  worker_->Drain(drain);
  if (vlm_grace.count() > 0) vlm_->Shutdown(vlm_grace);
  if (!run_id_.empty()) {
    const WorkerCounts wc = worker_->counts();
    (void)bank_->EndRun(run_id_, enqueued(), wc.committed, wc.failed);
  }
}

WorkerCounts AuditPipeline::counts() const { return worker_ ? worker_->counts() : WorkerCounts{}; }

int64_t AuditPipeline::enqueued() const {
  StatusOr<storage::StateCounts> c = bank_->CountsByState();
  return c.ok() ? std::max<int64_t>(0, c->total() - crops_at_open_) : 0;
}

}  // namespace visa::audit

// AuditWorker's bank writes: commits through the lease's fence, failures and releases, the
// writes held while the bank refuses them, and the sweep of expired leases (audit_worker.h).
#include <algorithm>
#include <set>

#include "audit/audit_worker.h"
#include "audit/log.h"

namespace visa::audit {

using WorkerClock = std::chrono::steady_clock;

// Whether a bank write failed for the bank's sake (a full disk, an I/O error, a damaged file,
// another writer holding it) rather than the record's or the crop's state.
bool AuditWorker::IsStorageFault(const Status& s) {
  switch (s.code()) {
    case StatusCode::kResourceExhausted:
    case StatusCode::kInternal:
    case StatusCode::kDataLoss:
    case StatusCode::kUnavailable:
      return true;
    default:
      return false;
  }
}

void AuditWorker::NoteStorageFault(const Status& s) {
  MutexLock lock(&mu_);
  ++counts_.storage_faults;
  retry_delay_ = retry_delay_.count() == 0 ? options_.storage_retry
                                           : std::min(retry_delay_ * 2, options_.storage_retry_max);
  next_retry_ = WorkerClock::now() + retry_delay_;
  if (storage_error_.empty()) {
    Log(LogLevel::kError, "worker.storage_down",
        {{"error", s.ToString()},
         {"action",
          "leasing stopped; answers kept and committed again when the bank takes "
          "writes"}});
  }
  storage_error_ = s.ToString();
}

void AuditWorker::NoteStorageOk() {
  MutexLock lock(&mu_);
  retry_delay_ = std::chrono::milliseconds(0);
  if (storage_error_.empty()) return;
  Log(LogLevel::kInfo, "worker.storage_recovered", {{"was", storage_error_}});
  storage_error_.clear();
}

Status AuditWorker::Write(const HeldWrite& w, bool* stale) {
  Status s;
  switch (w.kind) {
    case HeldWrite::Kind::kCommit: {
      StatusOr<int64_t> stored = CommitFenced({w.record});
      s = stored.status();
      if (stale != nullptr) *stale = stored.ok() && *stored == 0;
      break;
    }
    case HeldWrite::Kind::kFail:
      s = bank_->MarkFailed(w.record);  // fenced by w.record.crop.image_hash
      break;
    case HeldWrite::Kind::kRelease:
      s = bank_->ReleaseLease(w.record.key(), w.error, /*refund_attempt=*/false,
                              w.record.crop.image_hash);
      break;
  }
  if (s.ok() || IsStorageFault(s) || w.kind == HeldWrite::Kind::kCommit) return s;
  // The crop's state moved (e.g. it is done already): nothing to retry.
  Log(LogLevel::kWarn, "worker.state_failed", {{"key", w.record.key()}, {"error", s.ToString()}});
  return Status::Ok();
}

StatusOr<int64_t> AuditWorker::CommitFenced(const std::vector<AuditRecord>& commits) {
  StatusOr<storage::PutReport> r = bank_->CommitLeased(commits);
  if (!r.ok()) return r.status();
  if (!r->stale.empty()) {
    int64_t total = 0;
    {
      MutexLock lock(&mu_);
      counts_.stale_answers += static_cast<int64_t>(r->stale.size());
      total = counts_.stale_answers;
    }
    for (const std::string& key : r->stale) {
      Log(LogLevel::kWarn, "worker.stale_answer",
          {{"key", key},
           {"reason",
            "the crop was replaced (or its lease lost) while its request was out; the answer is "
            "dropped and the crop's current image is audited in its turn"},
           {"stale_answers", std::to_string(total)}});
    }
  }
  return r->inserted;
}

void AuditWorker::Hold(HeldWrite w, const Status& why) {
  NoteStorageFault(why);
  held_.push_back(std::move(w));
  MutexLock lock(&mu_);
  counts_.held = static_cast<int64_t>(held_.size());
}

void AuditWorker::RetryHeld() {
  // Commits first, in one batch; the rest one by one. Stops at the first refusal.
  std::vector<AuditRecord> commits;
  for (const HeldWrite& w : held_) {
    if (w.kind == HeldWrite::Kind::kCommit) commits.push_back(w.record);
  }
  int64_t committed = 0, failed = 0, released = 0;
  if (!commits.empty()) {
    StatusOr<int64_t> stored = CommitFenced(commits);
    if (!stored.ok()) {
      NoteStorageFault(stored.status());
      return;
    }
    committed = *stored;
  }
  std::vector<HeldWrite> still;
  for (HeldWrite& w : held_) {
    if (w.kind == HeldWrite::Kind::kCommit) continue;
    if (!still.empty()) {
      still.push_back(std::move(w));
      continue;
    }
    Status one = Write(w);
    if (!one.ok()) {
      NoteStorageFault(one);
      still.push_back(std::move(w));
    } else {
      ++(w.kind == HeldWrite::Kind::kFail ? failed : released);
    }
  }
  held_ = std::move(still);
  if (held_.empty()) NoteStorageOk();
  MutexLock lock(&mu_);
  counts_.committed += committed;
  counts_.failed += failed;
  counts_.released += released;
  counts_.held = static_cast<int64_t>(held_.size());
  NoteRate(counts_.committed);
  cv_.NotifyAll();
}

void AuditWorker::SweepExpiredLeases() {
  auto every = options_.expire_every;
  if (every.count() <= 0) {
    every = std::clamp<std::chrono::milliseconds>(
        options_.lease / 4, std::chrono::milliseconds(250), std::chrono::seconds(10));
  }
  next_sweep_ = WorkerClock::now() + every;
  std::set<std::string> mine;
  {
    MutexLock lock(&mu_);
    for (const auto& [key, item] : in_flight_) mine.insert(key);
    for (const Done& d : results_) mine.insert(d.item.crop.audit_key);
  }
  for (const HeldWrite& w : held_) mine.insert(w.record.key());
  for (const storage::LeasedCrop& c : deferred_) mine.insert(c.crop.audit_key);
  StatusOr<int64_t> n = bank_->ExpireLeases(
      [&mine](std::string_view key) { return mine.count(std::string(key)) > 0; });
  if (!n.ok()) {
    if (IsStorageFault(n.status())) NoteStorageFault(n.status());
    return;
  }
  if (*n > 0) {
    Log(LogLevel::kWarn, "worker.leases_expired", {{"count", std::to_string(*n)}});
    MutexLock lock(&mu_);
    counts_.expired += *n;
  }
}

}  // namespace visa::audit

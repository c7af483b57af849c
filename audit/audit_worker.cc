#include "audit/audit_worker.h"

#include <algorithm>
#include <utility>

#include "audit/crop_resize.h"
#include "audit/log.h"

namespace visa::audit {
namespace {

using Clock = std::chrono::steady_clock;

int64_t NowUnixMs() {
  return std::chrono::duration_cast<std::chrono::milliseconds>(
             std::chrono::system_clock::now().time_since_epoch())
      .count();
}

constexpr int kCommitTries = 5;

}  // namespace

AuditWorker::AuditWorker(storage::Bank* bank, vlm::VlmClient* vlm, WorkerOptions options)
    : bank_(bank), vlm_(vlm), options_(std::move(options)) {
  paused_ = options_.start_paused;
}

AuditWorker::~AuditWorker() { Drain(std::chrono::milliseconds(0)); }

void AuditWorker::Start() {
  if (started_.exchange(true)) return;
  // The first turn leases at once: the loop otherwise waits up to its 100 ms tick for a wake,
  // and a run whose crops were queued before Start sent nothing for that long.
  Wake();
  thread_ = std::thread([this] { Loop(); });
}

void AuditWorker::SetPaused(bool paused) {
  paused_ = paused;
  Wake();
}

void AuditWorker::Wake() {
  {
    MutexLock lock(&mu_);
    wake_ = true;
  }
  cv_.NotifyAll();
}

WorkerCounts AuditWorker::counts() const {
  MutexLock lock(&mu_);
  return counts_;
}

std::string AuditWorker::storage_error() const {
  MutexLock lock(&mu_);
  return storage_error_;
}

bool AuditWorker::StorageDown() const {
  MutexLock lock(&mu_);
  return !storage_error_.empty();
}

std::string AuditWorker::last_error() const {
  MutexLock lock(&mu_);
  return last_error_;
}

void AuditWorker::Drain(std::chrono::milliseconds deadline) {
  if (!started_ || joined_.exchange(true)) return;
  draining_ = true;
  Wake();
  auto until = Clock::now() + deadline;
  for (;;) {
    {
      MutexLock lock(&mu_);
      if (in_flight_.empty()) break;
    }
    if (Clock::now() >= until) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  // Whatever is still out is cancelled; its done callbacks arrive before Shutdown returns and
  // the loop releases those leases.
  vlm_->Shutdown(std::chrono::milliseconds(0));
  {
    MutexLock lock(&mu_);
    stop_ = true;
  }
  cv_.NotifyAll();
  thread_.join();
  WorkerCounts c = counts();
  Log(LogLevel::kInfo, "worker.drained",
      {{"committed", std::to_string(c.committed)},
       {"failed", std::to_string(c.failed)},
       {"released", std::to_string(c.released)}});
}

void AuditWorker::Loop() {
  for (;;) {
    std::deque<Done> got;
    bool stop = false;
    {
      MutexLock lock(&mu_);
      const auto until = Clock::now() + std::chrono::milliseconds(100);
      while (!stop_ && !wake_ && results_.empty() && cv_.WaitUntil(&mu_, until)) {
      }
      wake_ = false;
      got.swap(results_);
      stop = stop_ && in_flight_.empty();
    }
    if (!got.empty()) {
      // The capacity these answers freed is refilled first, so that the new requests travel
      // while this batch is committed (otherwise each round trip also waits for the commit).
      handling_ = static_cast<int64_t>(got.size());
      if (!draining_ && !paused_ && !StorageDown() && held_.empty()) LeaseAndSubmit();
      HandleResults(std::move(got));
      handling_ = 0;
    }
    if (const bool blocked = !vlm_->AnyEndpointHealthy(); blocked != blocked_logged_) {
      blocked_logged_ = blocked;
      if (blocked) {
        Log(LogLevel::kWarn, "worker.blocked", {{"reason", Blocked()}});
      } else {
        Log(LogLevel::kInfo, "worker.unblocked", {{"note", "a VLM endpoint answers again"}});
      }
    }
    const auto now = Clock::now();
    if (!held_.empty() && (stop || now >= next_retry_)) RetryHeld();
    if (stop) {
      MutexLock lock(&mu_);
      if (results_.empty()) break;
      continue;
    }
    if (now >= next_sweep_) SweepExpiredLeases();
    if (draining_ || paused_) continue;
    if (StorageDown()) {
      // No new work while the bank refuses writes; with nothing held, one lease is the probe.
      if (held_.empty() && now >= next_retry_) LeaseAndSubmit();
      continue;
    }
    // Keep leasing while the client has room and the queue has crops.
    while (!draining_ && !paused_ && !StorageDown() && LeaseAndSubmit() > 0) {
      MutexLock lock(&mu_);
      if (!results_.empty()) break;  // commit what came back first
    }
  }
  // Drained: what the bank still would not take goes back to pending, its lease not counted
  // (when even that fails, `visa serve` releases it at the next start).
  for (const HeldWrite& w : held_) {
    Status s = bank_->ReleaseLease(w.record.key(), "the bank refused the write: " + storage_error(),
                                   /*refund_attempt=*/true, w.record.crop.image_hash);
    Log(LogLevel::kWarn, "worker.held_dropped",
        {{"key", w.record.key()}, {"released", s.ok() ? "true" : "false"}});
  }
  held_.clear();
  // Leases never sent (their key's earlier answer was still out): back to pending, not counted.
  for (const storage::LeasedCrop& c : deferred_) {
    (void)bank_->ReleaseLease(c.crop.audit_key, "cancelled: the server was draining",
                              /*refund_attempt=*/true, c.crop.image_hash);
  }
  deferred_.clear();
}

bool AuditWorker::budget_spent() const {
  MutexLock lock(&mu_);
  return options_.max_commits > 0 && counts_.committed >= options_.max_commits;
}

int AuditWorker::LeaseAndSubmit() {
  int n = std::min(vlm_->FreeCapacity(), options_.lease_batch);
  if (options_.max_commits > 0) {
    // Within the budget: what is committed, in flight, back and not yet committed, or held.
    MutexLock lock(&mu_);
    const int64_t in_hand = counts_.committed + static_cast<int64_t>(in_flight_.size()) +
                            static_cast<int64_t>(results_.size()) + handling_ +
                            static_cast<int64_t>(held_.size()) +
                            static_cast<int64_t>(deferred_.size());
    n = static_cast<int>(
        std::min<int64_t>(n, std::max<int64_t>(0, options_.max_commits - in_hand)));
  }
  if (n <= 0) return 0;
  if (StorageDown()) n = 1;  // a probe
  StatusOr<std::vector<storage::LeasedCrop>> leased = bank_->LeasePending(n, options_.lease);
  if (!leased.ok()) {
    if (IsStorageFault(leased.status())) NoteStorageFault(leased.status());
    MutexLock lock(&mu_);
    if (last_error_ != leased.status().ToString()) {
      last_error_ = leased.status().ToString();
      Log(LogLevel::kError, "worker.lease_failed", {{"error", last_error_}});
    }
    return 0;
  }
  if (!leased->empty()) NoteStorageOk();  // the lease was a committed write
  return SubmitLeased(std::move(leased).value());
}

int AuditWorker::SubmitLeased(std::vector<storage::LeasedCrop> leased) {
  // The deferred crops whose key has no request out any more go first.
  std::vector<storage::LeasedCrop> ready, waiting;
  {
    MutexLock lock(&mu_);
    for (storage::LeasedCrop& c : deferred_) {
      (in_flight_.count(c.crop.audit_key) ? waiting : ready).push_back(std::move(c));
    }
  }
  deferred_ = std::move(waiting);
  for (storage::LeasedCrop& c : leased) ready.push_back(std::move(c));
  int submitted = 0;
  for (storage::LeasedCrop& c : ready) {
    std::string key = c.crop.audit_key;
    {
      MutexLock lock(&mu_);
      auto out = in_flight_.find(key);
      if (out != in_flight_.end()) {
        // Another image under a key whose earlier request is out: the crop was replaced
        // meanwhile. It waits for that answer (dropped as stale at its commit).
        if (out->second.crop.image_hash != c.crop.image_hash) deferred_.push_back(std::move(c));
        continue;  // the same image: still ours (its lease was taken again elsewhere)
      }
    }
    if (c.jpeg.empty()) {  // file-backed: its bytes are in its file
      StatusOr<std::string> bytes =
          options_.read_image
              ? options_.read_image(c.crop)
              : Status::FailedPrecondition(
                    "crop " + key +
                    ": its image is not in the bank (`visa audit` queued it from its file): "
                    "audit it with `visa audit` and its manifest");
      if (!bytes.ok()) {
        FailUnsent(c, bytes.status().message());
        continue;
      }
      c.jpeg = std::move(bytes).value();
    }
    {
      MutexLock lock(&mu_);
      in_flight_[key] = InFlight{c.crop, c.attempts, c.created_unix_ms};
    }
    if (Status r = ResizeToPixelBudget(options_.max_crop_pixels, &c.jpeg); !r.ok()) {
      // Sent as stored: the VLM judges what it can (the intake checked the image).
      Log(LogLevel::kWarn, "worker.resize_failed", {{"key", key}, {"error", r.message()}});
    }
    Status s = vlm_->Submit(vlm::VlmRequest{key, std::move(c.jpeg), options_.prompt},
                            [this](vlm::VlmResult r) {
                              MutexLock lock(&mu_);
                              auto it = in_flight_.find(r.key);
                              if (it == in_flight_.end()) return;  // cannot happen
                              results_.push_back(Done{std::move(it->second), std::move(r)});
                              in_flight_.erase(it);
                              cv_.NotifyAll();
                            });
    if (!s.ok()) {
      {
        MutexLock lock(&mu_);
        in_flight_.erase(key);
        ++counts_.released;
      }
      HeldWrite release{HeldWrite::Kind::kRelease, {}, s.message()};
      release.record.crop = c.crop;
      if (Status r = Write(release); !r.ok()) Hold(std::move(release), r);
      continue;
    }
    ++submitted;
  }
  MutexLock lock(&mu_);
  counts_.submitted += submitted;
  return submitted;
}

void AuditWorker::FailUnsent(const storage::LeasedCrop& c, const std::string& why) {
  HeldWrite w{HeldWrite::Kind::kFail, {}, ""};
  w.record.crop = c.crop;
  w.record.status = AuditStatus::kFailed;
  w.record.error = why;
  w.record.prompt_version = options_.prompt_version;
  w.record.created_unix_ms = c.created_unix_ms;
  w.record.completed_unix_ms = NowUnixMs();
  Log(LogLevel::kWarn, "worker.failed", {{"key", c.crop.audit_key}, {"reason", why}});
  if (Status s = Write(w); !s.ok()) {
    Hold(std::move(w), s);
    return;
  }
  MutexLock lock(&mu_);
  ++counts_.failed;
}

void AuditWorker::HandleResults(std::deque<Done> results) {
  std::vector<AuditRecord> commits;
  commits.reserve(results.size());
  int64_t failed = 0, released = 0;
  for (Done& d : results) {
    const vlm::VlmResult& r = d.result;
    const std::string key = d.item.crop.audit_key;
    if (r.status.ok() || r.oversized) {
      AuditRecord rec;
      rec.crop = std::move(d.item.crop);
      if (r.oversized) {
        // An answer, but too long to read: invalid, with the start of what came (bounded).
        rec.status = AuditStatus::kInvalid;
        rec.error = r.status.message();
        rec.raw_response = r.content;
      } else {
        CanonicalizeInto(r.content, r.finish_reason, options_.canonicalize, &rec);
      }
      rec.model = r.model;
      rec.prompt_version = options_.prompt_version;
      rec.endpoint = r.endpoint;
      rec.attempts = r.attempts;
      rec.latency_ms = r.latency_ms;
      rec.prompt_tokens = r.prompt_tokens;
      rec.completion_tokens = r.completion_tokens;
      rec.created_unix_ms = d.item.created_unix_ms;
      rec.completed_unix_ms = NowUnixMs();
      commits.push_back(std::move(rec));
      continue;
    }
    HeldWrite w;
    w.record.crop = d.item.crop;
    if (r.status.code() == StatusCode::kCancelled) {
      w.kind = HeldWrite::Kind::kRelease;
      w.error = "cancelled: the server was draining";
      ++released;
    } else if (r.permanent || d.item.attempts >= options_.max_leases) {
      std::string why = r.permanent ? r.status.message()
                                    : "gave up after " + std::to_string(d.item.attempts) +
                                          " leases: " + r.status.message();
      // The failure is the crop's record: the reason, and where and when it happened.
      w.kind = HeldWrite::Kind::kFail;
      w.record.status = AuditStatus::kFailed;
      w.record.error = why;
      w.record.prompt_version = options_.prompt_version;
      w.record.endpoint = r.endpoint;
      w.record.latency_ms = r.latency_ms;
      w.record.created_unix_ms = d.item.created_unix_ms;
      w.record.completed_unix_ms = NowUnixMs();
      Log(LogLevel::kWarn, "worker.failed", {{"key", key}, {"reason", why}});
      ++failed;
    } else {
      w.kind = HeldWrite::Kind::kRelease;
      w.error = r.status.message();
      Log(LogLevel::kInfo, "worker.retry_later", {{"key", key}, {"reason", r.status.message()}});
      ++released;
    }
    if (Status s = Write(w); !s.ok()) {
      --(w.kind == HeldWrite::Kind::kFail ? failed : released);  // counted when it is written
      Hold(std::move(w), s);
    }
  }

  int64_t committed = 0;
  if (!commits.empty()) {
    StatusOr<int64_t> stored = Status::Unavailable("not tried");
    for (int attempt = 0; attempt < kCommitTries; ++attempt) {
      stored = CommitFenced(commits);
      if (stored.ok() || stored.status().code() != StatusCode::kUnavailable) break;
      std::this_thread::sleep_for(std::chrono::milliseconds(50 << attempt));
    }
    const Status s = stored.status();
    if (s.ok()) {
      committed = *stored;
      NoteStorageOk();
    } else if (s.code() != StatusCode::kInvalidArgument) {
      // The bank could not store them (a full disk, an I/O error): not the crops' fault. The
      // answers are kept and committed again once the bank takes writes.
      Log(LogLevel::kWarn, "worker.commit_held",
          {{"answers", std::to_string(commits.size())}, {"error", s.ToString()}});
      for (AuditRecord& rec : commits) Hold({HeldWrite::Kind::kCommit, std::move(rec), ""}, s);
    } else {
      // One record is at fault (INVALID_ARGUMENT names it): commit one by one; a record the
      // bank refuses marks its crop failed with the reason.
      Log(LogLevel::kWarn, "worker.batch_commit_failed", {{"error", s.ToString()}});
      for (AuditRecord& rec : commits) {
        HeldWrite w{HeldWrite::Kind::kCommit, std::move(rec), ""};
        bool stale = false;
        Status one = Write(w, &stale);
        if (one.ok()) {
          committed += stale ? 0 : 1;
          continue;
        }
        if (one.code() != StatusCode::kInvalidArgument) {
          Hold(std::move(w), one);
          continue;
        }
        HeldWrite fail{HeldWrite::Kind::kFail, {}, ""};
        fail.record.crop = w.record.crop;
        fail.record.status = AuditStatus::kFailed;
        fail.record.error = "commit refused: " + one.message();
        fail.record.created_unix_ms = w.record.created_unix_ms;
        if (Status mf = Write(fail); !mf.ok()) {
          Hold(std::move(fail), mf);
        } else {
          ++failed;
        }
      }
    }
  }
  MutexLock lock(&mu_);
  counts_.committed += committed;
  counts_.failed += failed;
  counts_.released += released;
  NoteRate(counts_.committed);
}

void AuditWorker::NoteRate(int64_t committed) {
  auto now = Clock::now();
  if (rate_samples_.empty() || now - rate_samples_.back().first >= std::chrono::milliseconds(250)) {
    rate_samples_.emplace_back(now, committed);
  } else {
    rate_samples_.back().second = committed;
  }
  while (rate_samples_.size() > 2 && now - rate_samples_.front().first > std::chrono::seconds(10)) {
    rate_samples_.pop_front();
  }
}

WorkProgress AuditWorker::Progress(int64_t remaining) const {
  WorkProgress p;
  double rate = 0;
  {
    MutexLock lock(&mu_);
    if (rate_samples_.size() >= 2) {
      auto now = Clock::now();
      double dt = std::chrono::duration<double>(now - rate_samples_.front().first).count();
      if (dt > 0.2) {
        rate = static_cast<double>(counts_.committed - rate_samples_.front().second) / dt;
      }
    }
  }
  p.rate_per_s = rate;
  p.eta_s = remaining == 0 ? 0 : rate > 0 ? static_cast<double>(remaining) / rate : -1;
  p.paused = paused_;
  p.draining = draining_;
  {
    MutexLock lock(&mu_);
    p.storage_error = storage_error_;
    p.answers_held = counts_.held;
  }
  vlm::ClientStats st = vlm_->Stats();
  for (const vlm::EndpointStats& e : st.endpoints) {
    EndpointProgress f;
    f.base_url = e.base_url;
    f.in_flight = e.in_flight;
    f.max_in_flight = e.max_in_flight;
    f.requests = e.succeeded + e.failed_attempts;
    f.successes = e.succeeded;
    f.failures = e.failed_attempts;
    f.retries = e.retried;
    f.mean_latency_ms = e.mean_latency_ms;
    f.healthy = e.breaker == vlm::BreakerState::kClosed;
    if (!f.healthy) f.last_error = e.last_error;
    p.endpoints.push_back(std::move(f));
  }
  return p;
}

std::string AuditWorker::Blocked() const {
  if (vlm_->AnyEndpointHealthy()) return "";
  return "no VLM endpoint answers (their circuit breakers are open and probe them); queries are "
         "served, audits wait";
}

}  // namespace visa::audit

#include "server/audit_worker.h"

#include <algorithm>

#include "server/log.h"

namespace visa::server {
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
  thread_ = std::thread([this] { Loop(); });
}

void AuditWorker::SetPaused(bool paused) {
  paused_ = paused;
  Wake();
}

void AuditWorker::Wake() {
  {
    std::lock_guard<std::mutex> lock(mu_);
    wake_ = true;
  }
  cv_.notify_all();
}

WorkerCounts AuditWorker::counts() const {
  std::lock_guard<std::mutex> lock(mu_);
  return counts_;
}

std::string AuditWorker::last_error() const {
  std::lock_guard<std::mutex> lock(mu_);
  return last_error_;
}

void AuditWorker::Drain(std::chrono::milliseconds deadline) {
  if (!started_ || joined_.exchange(true)) return;
  draining_ = true;
  Wake();
  auto until = Clock::now() + deadline;
  for (;;) {
    {
      std::lock_guard<std::mutex> lock(mu_);
      if (in_flight_.empty()) break;
    }
    if (Clock::now() >= until) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  // Whatever is still out is cancelled; its done callbacks arrive before Shutdown returns and
  // the loop releases those leases.
  vlm_->Shutdown(std::chrono::milliseconds(0));
  {
    std::lock_guard<std::mutex> lock(mu_);
    stop_ = true;
  }
  cv_.notify_all();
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
      std::unique_lock<std::mutex> lock(mu_);
      cv_.wait_for(lock, std::chrono::milliseconds(100),
                   [this] { return stop_ || wake_ || !results_.empty(); });
      wake_ = false;
      got.swap(results_);
      stop = stop_ && in_flight_.empty();
    }
    if (!got.empty()) HandleResults(std::move(got));
    if (const bool blocked = !vlm_->AnyEndpointHealthy(); blocked != blocked_logged_) {
      blocked_logged_ = blocked;
      if (blocked) {
        Log(LogLevel::kWarn, "worker.blocked", {{"reason", Blocked()}});
      } else {
        Log(LogLevel::kInfo, "worker.unblocked", {{"note", "a VLM endpoint answers again"}});
      }
    }
    if (stop) {
      std::lock_guard<std::mutex> lock(mu_);
      if (results_.empty()) break;
      continue;
    }
    if (!draining_ && !paused_) {
      // Keep leasing while the client has room and the queue has crops.
      while (!draining_ && !paused_ && LeaseAndSubmit() > 0) {
        std::lock_guard<std::mutex> lock(mu_);
        if (!results_.empty()) break;  // commit what came back first
      }
    }
  }
}

int AuditWorker::LeaseAndSubmit() {
  int n = std::min(vlm_->FreeCapacity(), options_.lease_batch);
  if (n <= 0) return 0;
  StatusOr<std::vector<storage::LeasedCrop>> leased = bank_->LeasePending(n, options_.lease);
  if (!leased.ok()) {
    std::lock_guard<std::mutex> lock(mu_);
    if (last_error_ != leased.status().ToString()) {
      last_error_ = leased.status().ToString();
      Log(LogLevel::kError, "worker.lease_failed", {{"error", last_error_}});
    }
    return 0;
  }
  int submitted = 0;
  for (storage::LeasedCrop& c : *leased) {
    std::string key = c.crop.audit_key;
    {
      std::lock_guard<std::mutex> lock(mu_);
      in_flight_[key] = InFlight{c.crop, c.attempts, c.created_unix_ms};
    }
    Status s = vlm_->Submit(vlm::VlmRequest{key, std::move(c.jpeg), options_.prompt},
                            [this](vlm::VlmResult r) {
                              std::lock_guard<std::mutex> lock(mu_);
                              auto it = in_flight_.find(r.key);
                              if (it == in_flight_.end()) return;  // cannot happen
                              results_.push_back(Done{std::move(it->second), std::move(r)});
                              in_flight_.erase(it);
                              cv_.notify_all();
                            });
    if (!s.ok()) {
      {
        std::lock_guard<std::mutex> lock(mu_);
        in_flight_.erase(key);
        ++counts_.released;
      }
      Status r = bank_->ReleaseLease(key, s.message());
      if (!r.ok()) Log(LogLevel::kWarn, "worker.release_failed", {{"error", r.ToString()}});
      continue;
    }
    ++submitted;
  }
  std::lock_guard<std::mutex> lock(mu_);
  counts_.submitted += submitted;
  return submitted;
}

void AuditWorker::HandleResults(std::deque<Done> results) {
  std::vector<AuditRecord> commits;
  commits.reserve(results.size());
  int64_t failed = 0, released = 0;
  for (Done& d : results) {
    const vlm::VlmResult& r = d.result;
    const std::string& key = d.item.crop.audit_key;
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
    Status s;
    if (r.status.code() == StatusCode::kCancelled) {
      s = bank_->ReleaseLease(key, "cancelled: the server was draining");
      ++released;
    } else if (r.permanent || d.item.attempts >= options_.max_leases) {
      std::string why = r.permanent ? r.status.message()
                                    : "gave up after " + std::to_string(d.item.attempts) +
                                          " leases: " + r.status.message();
      // The failure is the crop's record: the reason, and where and when it happened.
      AuditRecord failure;
      failure.crop = d.item.crop;
      failure.status = AuditStatus::kFailed;
      failure.error = why;
      failure.prompt_version = options_.prompt_version;
      failure.endpoint = r.endpoint;
      failure.latency_ms = r.latency_ms;
      failure.created_unix_ms = d.item.created_unix_ms;
      failure.completed_unix_ms = NowUnixMs();
      s = bank_->MarkFailed(failure);
      Log(LogLevel::kWarn, "worker.failed", {{"key", key}, {"reason", why}});
      ++failed;
    } else {
      s = bank_->ReleaseLease(key, r.status.message());
      Log(LogLevel::kInfo, "worker.retry_later", {{"key", key}, {"reason", r.status.message()}});
      ++released;
    }
    if (!s.ok())
      Log(LogLevel::kWarn, "worker.state_failed", {{"key", key}, {"error", s.ToString()}});
  }

  int64_t committed = 0;
  if (!commits.empty()) {
    Status s;
    for (int attempt = 0; attempt < kCommitTries; ++attempt) {
      s = bank_->CommitAudits(commits);
      if (s.ok() || s.code() != StatusCode::kUnavailable) break;
      std::this_thread::sleep_for(std::chrono::milliseconds(50 << attempt));
    }
    if (s.ok()) {
      committed = static_cast<int64_t>(commits.size());
    } else {
      // One record may be at fault (INVALID_ARGUMENT names it): commit one by one; a record
      // the bank refuses marks its crop failed with the reason.
      Log(LogLevel::kWarn, "worker.batch_commit_failed", {{"error", s.ToString()}});
      for (const AuditRecord& rec : commits) {
        Status one = bank_->CommitAudits({rec});
        if (one.ok()) {
          ++committed;
        } else if (one.code() == StatusCode::kUnavailable) {
          Status rel = bank_->ReleaseLease(rec.key(), one.message());
          (void)rel;
          ++released;
        } else {
          Status mf = bank_->MarkFailed(rec.key(), "commit refused: " + one.message());
          (void)mf;
          ++failed;
        }
      }
    }
  }
  std::lock_guard<std::mutex> lock(mu_);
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

void AuditWorker::FillProgress(int64_t remaining, v1::Progress* p) const {
  double rate = 0;
  {
    std::lock_guard<std::mutex> lock(mu_);
    if (rate_samples_.size() >= 2) {
      auto now = Clock::now();
      double dt = std::chrono::duration<double>(now - rate_samples_.front().first).count();
      if (dt > 0.2) {
        rate = static_cast<double>(counts_.committed - rate_samples_.front().second) / dt;
      }
    }
  }
  p->set_rate_per_s(rate);
  p->set_eta_s(remaining == 0 ? 0 : rate > 0 ? static_cast<double>(remaining) / rate : -1);
  p->set_paused(paused_);
  p->set_draining(draining_);
  vlm::ClientStats st = vlm_->Stats();
  for (const vlm::EndpointStats& e : st.endpoints) {
    v1::EndpointFigures* f = p->add_endpoints();
    f->set_base_url(e.base_url);
    f->set_in_flight(e.in_flight);
    f->set_max_in_flight(e.max_in_flight);
    f->set_requests(e.succeeded + e.failed_attempts);
    f->set_successes(e.succeeded);
    f->set_failures(e.failed_attempts);
    f->set_retries(e.retried);
    f->set_mean_latency_ms(e.mean_latency_ms);
    f->set_healthy(e.breaker == vlm::BreakerState::kClosed);
    if (e.breaker != vlm::BreakerState::kClosed) f->set_last_error(e.last_error);
  }
}

std::string AuditWorker::Blocked() const {
  if (vlm_->AnyEndpointHealthy()) return "";
  return "no VLM endpoint answers (their circuit breakers are open and probe them); queries are "
         "served, audits wait";
}

}  // namespace visa::server

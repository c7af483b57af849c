#include "fetch/audit_fetcher.h"
#include "core/view_key.h"

#include <algorithm>

namespace visa::fetch {
namespace {

using Clock = std::chrono::steady_clock;

// A record the bank will not replace on its own (see the header): kept without a lifetime.
bool SettledRecord(const AuditRecord* r) {
  return r != nullptr && (r->status == AuditStatus::kValid || r->status == AuditStatus::kRepaired);
}

Clock::time_point MissExpiry(Clock::time_point now, Clock::duration lifetime) {
  if (lifetime <= Clock::duration::zero()) return now;
  if (lifetime >= Clock::time_point::max() - now) return Clock::time_point::max();
  return now + lifetime;
}

}  // namespace

const AuditRecord* FrameAudits::Find(const std::string& key) const {
  auto it = records_.find(key);
  return it == records_.end() ? nullptr : it->second.get();
}

trainer::AuditLookup FrameAudits::Lookup() const {
  return [this](const std::string& key) { return Find(key); };
}

AuditFetcher::AuditFetcher(std::unique_ptr<AuditSource> source, FetcherOptions options)
    : source_(std::move(source)), options_(options) {
  worker_ = std::thread([this] { Worker(); });
}

AuditFetcher::~AuditFetcher() {
  {
    MutexLock l(&mu_);
    stop_ = true;
    queue_.clear();
  }
  cv_.NotifyAll();
  source_->Cancel();  // a prefetch retrying through an outage ends now
  worker_.join();
}

Clock::time_point AuditFetcher::Now() const { return options_.now ? options_.now() : Clock::now(); }

bool AuditFetcher::Fresh(std::unordered_map<std::string, Entry>::const_iterator it,
                         Clock::time_point now) const {
  return it != cache_.end() &&
         (it->second.expires == Clock::time_point::max() || now < it->second.expires);
}

void AuditFetcher::Put(const std::string& key, Value v, Clock::time_point expires) {
  auto it = cache_.find(key);
  if (it != cache_.end()) {
    it->second.value = std::move(v);
    it->second.expires = expires;
    lru_.splice(lru_.begin(), lru_, it->second.lru);
    return;
  }
  lru_.push_front(key);
  cache_[key] = Entry{std::move(v), expires, lru_.begin()};
  while (cache_.size() > std::max<size_t>(options_.cache_capacity, 1)) {
    cache_.erase(lru_.back());
    lru_.pop_back();
    ++stats_.evictions;
  }
}

Status AuditFetcher::Load(const std::vector<std::string>& keys) {
  for (size_t start = 0; start < keys.size(); start += std::max<size_t>(options_.max_batch, 1)) {
    std::vector<std::string> batch(
        keys.begin() + start,
        keys.begin() + std::min(keys.size(), start + std::max<size_t>(options_.max_batch, 1)));
    uint64_t refreshes_before;
    {
      MutexLock l(&mu_);
      refreshes_before = refreshes_;
    }
    std::vector<AuditRecord> found;
    Status s = source_->BatchGet(batch, &found);
    MutexLock l(&mu_);
    ++stats_.source_calls;
    if (!s.ok()) return s;
    // Read before a Refresh: kept for the caller of this load, expired for everyone after.
    const bool stale = refreshes_ != refreshes_before;
    const Clock::time_point miss_expiry =
        stale ? Clock::time_point::min() : MissExpiry(Now(), options_.miss_lifetime);
    std::unordered_map<std::string, Value> got;
    for (AuditRecord& r : found) {
      // By instance: an instance's chosen audit may be one of its views ("X#v2").
      std::string k(InstanceKeyOfKey(r.key()));
      got[k] = std::make_shared<const AuditRecord>(std::move(r));
    }
    for (const std::string& k : batch) {
      auto it = got.find(k);
      Value v = it == got.end() ? nullptr : it->second;
      const Clock::time_point expires =
          SettledRecord(v.get()) && !stale ? Clock::time_point::max() : miss_expiry;
      Put(k, std::move(v), expires);
    }
  }
  return Status::Ok();
}

StatusOr<FrameAudits> AuditFetcher::Fetch(const std::vector<std::string>& keys) {
  FrameAudits out;
  std::vector<std::string> missing;
  {
    MutexLock l(&mu_);
    const Clock::time_point now = Now();
    for (const std::string& k : keys) {
      auto it = cache_.find(k);
      if (!Fresh(it, now)) {
        ++stats_.misses;
        if (it != cache_.end()) ++stats_.expired;
        missing.push_back(k);
        continue;
      }
      ++stats_.hits;
      lru_.splice(lru_.begin(), lru_, it->second.lru);
      if (it->second.value) out.records_[k] = it->second.value;
    }
  }
  if (missing.empty()) return out;
  std::sort(missing.begin(), missing.end());
  missing.erase(std::unique(missing.begin(), missing.end()), missing.end());
  VISA_RETURN_IF_ERROR(Load(missing));
  MutexLock l(&mu_);
  for (const std::string& k : missing) {
    auto it = cache_.find(k);
    if (it != cache_.end() && it->second.value) out.records_[k] = it->second.value;
  }
  return out;
}

void AuditFetcher::Prefetch(std::vector<std::string> keys) {
  {
    MutexLock l(&mu_);
    if (stop_) return;
    queue_.push_back(std::move(keys));
    while (queue_.size() > std::max<size_t>(options_.max_queued_prefetches, 1)) {
      queue_.pop_front();
    }
  }
  cv_.NotifyAll();
}

void AuditFetcher::Refresh(bool records) {
  MutexLock l(&mu_);
  ++refreshes_;
  for (auto it = cache_.begin(); it != cache_.end();) {
    if (records || !SettledRecord(it->second.value.get())) {
      lru_.erase(it->second.lru);
      it = cache_.erase(it);
    } else {
      ++it;
    }
  }
}

void AuditFetcher::WaitForPrefetches() {
  MutexLock l(&mu_);
  while (!stop_ && (!queue_.empty() || busy_)) cv_.Wait(&mu_);
}

FetcherStats AuditFetcher::stats() const {
  MutexLock l(&mu_);
  return stats_;
}

void AuditFetcher::Worker() {
  while (true) {
    std::vector<std::string> missing;
    {
      MutexLock l(&mu_);
      while (!stop_ && queue_.empty()) cv_.Wait(&mu_);
      if (stop_) return;
      std::vector<std::string> keys = std::move(queue_.front());
      queue_.pop_front();
      busy_ = true;
      const Clock::time_point now = Now();
      for (const std::string& k : keys) {
        if (!Fresh(cache_.find(k), now)) missing.push_back(k);
      }
    }
    std::sort(missing.begin(), missing.end());
    missing.erase(std::unique(missing.begin(), missing.end()), missing.end());
    Status s = missing.empty() ? Status::Ok() : Load(missing);
    MutexLock l(&mu_);
    if (s.ok()) stats_.prefetched_keys += static_cast<int64_t>(missing.size());
    busy_ = false;
    cv_.NotifyAll();
  }
}

}  // namespace visa::fetch

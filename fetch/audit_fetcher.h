// Audits for training frames: an LRU cache (by audit key, including "this key has no audit")
// in front of an AuditSource, and background prefetch of the frames to come.
//
// Audits that arrive later (a trainer reading a bank or a server while generation runs): a
// key without an audit is cached for `miss_lifetime` only (default 30 s), then the next Fetch
// or Prefetch of it asks the source again; Refresh() drops the cached misses at once. A record
// whose status is invalid or failed is kept the same way, because the bank can still give its
// instance another audit: the re-audit policy audits the instance's next view
// (storage/reaudit.h), retry-failed audits a failed crop again. A valid or repaired record is
// kept until it is evicted or Refresh(/*records=*/true): it changes in the bank only when
// the re-audit policy with a reliability floor R audits a further view because it is below R
// and that view is more reliable, when a higher R is set, when an admin replaces the crop, or
// when an import or merge writes the key.
//
//   AuditFetcher fetcher(std::move(source), {.cache_capacity = 200000});
//   fetcher.Prefetch(keys_of_frame(t + 1));          // returns at once
//   StatusOr<FrameAudits> a = fetcher.Fetch(keys_of_frame(t));
//   trainer::ComputeVisaFrame(frame, grid, labels, logits, a->Lookup(), options);
//
// Thread safety: Fetch and Prefetch may be called from any threads. One background thread
// runs the prefetches, in order; the destructor drops queued prefetches and joins it. Records
// are shared between the cache and the FrameAudits handed out (immutable once cached).
#ifndef VISA_FETCH_AUDIT_FETCHER_H_
#define VISA_FETCH_AUDIT_FETCHER_H_

#include <chrono>
#include <cstdint>
#include <deque>
#include <functional>
#include <list>
#include <memory>
#include <string>
#include <thread>
#include <unordered_map>
#include <vector>

#include "core/mutex.h"
#include "fetch/audit_source.h"
#include "trainer/audit_match.h"

namespace visa::fetch {

// The audits of one frame's keys (those that have one).
class FrameAudits {
 public:
  const AuditRecord* Find(const std::string& key) const;
  // A lookup for ComputeVisaFrame; valid while this object lives.
  trainer::AuditLookup Lookup() const;
  size_t size() const { return records_.size(); }

 private:
  friend class AuditFetcher;
  std::unordered_map<std::string, std::shared_ptr<const AuditRecord>> records_;
};

// How long a key without a usable audit stays cached by default.
inline constexpr std::chrono::seconds kDefaultMissLifetime{30};

struct FetcherOptions {
  size_t cache_capacity = 100000;     // keys (found or known absent)
  size_t max_batch = 512;             // keys per source call
  size_t max_queued_prefetches = 64;  // frames; older ones are dropped beyond this
  // How long a key without an audit, or with an invalid or failed one, stays cached; after
  // it the key is asked for again. 0: at every Fetch. duration::max(): for ever (a source
  // that never changes: an export, records in memory).
  std::chrono::steady_clock::duration miss_lifetime = kDefaultMissLifetime;
  // The clock lifetimes are measured on; null: steady_clock::now (tests pass their own).
  std::function<std::chrono::steady_clock::time_point()> now = nullptr;
};

struct FetcherStats {
  int64_t hits = 0, misses = 0;  // Fetch lookups answered by the cache or not
  int64_t source_calls = 0;      // BatchGet calls made (Fetch and prefetch)
  int64_t prefetched_keys = 0;   // keys loaded in the background
  int64_t evictions = 0;
  int64_t expired = 0;  // Fetch lookups of a cached miss past its lifetime (counted in misses)
};

class AuditFetcher {
 public:
  AuditFetcher(std::unique_ptr<AuditSource> source, FetcherOptions options = {});
  ~AuditFetcher();
  AuditFetcher(const AuditFetcher&) = delete;
  AuditFetcher& operator=(const AuditFetcher&) = delete;

  // The audits of `keys`, from the cache or the source (missing keys loaded in batches).
  // Errors are the source's; the cache keeps what was loaded.
  StatusOr<FrameAudits> Fetch(const std::vector<std::string>& keys) VISA_EXCLUDES(mu_);
  // Loads the keys not cached yet in the background; errors there are counted, not raised
  // (the next Fetch of those keys retries them).
  void Prefetch(std::vector<std::string> keys) VISA_EXCLUDES(mu_);
  // Blocks until every queued prefetch has run (for tests and epoch boundaries).
  void WaitForPrefetches() VISA_EXCLUDES(mu_);
  // Drops the cached misses (keys without an audit, records invalid or failed), so that the
  // next Fetch asks the source for them whatever their lifetime; with `records`, every cached
  // record too. A load under way when it is called (a prefetch) still fills the cache, with
  // what it read marked expired.
  void Refresh(bool records = false) VISA_EXCLUDES(mu_);
  FetcherStats stats() const VISA_EXCLUDES(mu_);

 private:
  using Value = std::shared_ptr<const AuditRecord>;  // null: known to have no audit
  struct Entry {
    Value value;
    std::chrono::steady_clock::time_point expires;  // max(): a usable record, kept
    std::list<std::string>::iterator lru;
  };
  std::chrono::steady_clock::time_point Now() const;
  // Whether `it` is in the cache and not past its lifetime.
  bool Fresh(std::unordered_map<std::string, Entry>::const_iterator it,
             std::chrono::steady_clock::time_point now) const VISA_REQUIRES(mu_);
  // Loads `keys` from the source into the cache.
  Status Load(const std::vector<std::string>& keys) VISA_EXCLUDES(mu_);
  void Put(const std::string& key, Value v, std::chrono::steady_clock::time_point expires)
      VISA_REQUIRES(mu_);
  void Worker() VISA_EXCLUDES(mu_);

  std::unique_ptr<AuditSource> source_;
  const FetcherOptions options_;
  mutable Mutex mu_;
  std::unordered_map<std::string, Entry> cache_ VISA_GUARDED_BY(mu_);
  std::list<std::string> lru_ VISA_GUARDED_BY(mu_);  // front = most recent
  FetcherStats stats_ VISA_GUARDED_BY(mu_);
  std::deque<std::vector<std::string>> queue_ VISA_GUARDED_BY(mu_);
  bool busy_ VISA_GUARDED_BY(mu_) = false;
  uint64_t refreshes_ VISA_GUARDED_BY(mu_) = 0;  // Refresh calls so far
  bool stop_ VISA_GUARDED_BY(mu_) = false;
  CondVar cv_;
  std::thread worker_;
};

}  // namespace visa::fetch

#endif  // VISA_FETCH_AUDIT_FETCHER_H_

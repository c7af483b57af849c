// Audits for training frames: an LRU cache (by audit key, including "this key has no audit")
// in front of an AuditSource, and background prefetch of the frames to come.
//
//   AuditFetcher fetcher(std::move(source), {.cache_capacity = 200000});
//   fetcher.Prefetch(keys_of_frame(t + 1));          // returns at once
//   StatusOr<FrameAudits> a = fetcher.Fetch(keys_of_frame(t));
//   ComputeVisaFrame(frame, grid, labels, logits, a->Lookup(), options);
//
// Thread safety: Fetch and Prefetch may be called from any threads. One background thread
// runs the prefetches, in order; the destructor drops queued prefetches and joins it. Records
// are shared between the cache and the FrameAudits handed out (immutable once cached).
#ifndef VISA_TRAINER_AUDIT_FETCHER_H_
#define VISA_TRAINER_AUDIT_FETCHER_H_

#include <cstdint>
#include <deque>
#include <list>
#include <memory>
#include <string>
#include <thread>
#include <unordered_map>
#include <vector>

#include "core/mutex.h"
#include "trainer/audit_match.h"
#include "trainer/audit_source.h"

namespace visa::trainer {

// The audits of one frame's keys (those that have one).
class FrameAudits {
 public:
  const AuditRecord* Find(const std::string& key) const;
  // A lookup for ComputeVisaFrame; valid while this object lives.
  AuditLookup Lookup() const;
  size_t size() const { return records_.size(); }

 private:
  friend class AuditFetcher;
  std::unordered_map<std::string, std::shared_ptr<const AuditRecord>> records_;
};

struct FetcherOptions {
  size_t cache_capacity = 100000;     // keys (found or known absent)
  size_t max_batch = 512;             // keys per source call
  size_t max_queued_prefetches = 64;  // frames; older ones are dropped beyond this
};

struct FetcherStats {
  int64_t hits = 0, misses = 0;  // Fetch lookups answered by the cache or not
  int64_t source_calls = 0;      // BatchGet calls made (Fetch and prefetch)
  int64_t prefetched_keys = 0;   // keys loaded in the background
  int64_t evictions = 0;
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
  FetcherStats stats() const VISA_EXCLUDES(mu_);

 private:
  using Value = std::shared_ptr<const AuditRecord>;  // null: known to have no audit
  struct Entry {
    Value value;
    std::list<std::string>::iterator lru;
  };
  // Loads `keys` from the source into the cache.
  Status Load(const std::vector<std::string>& keys) VISA_EXCLUDES(mu_);
  void Put(const std::string& key, Value v) VISA_REQUIRES(mu_);
  void Worker() VISA_EXCLUDES(mu_);

  std::unique_ptr<AuditSource> source_;
  const FetcherOptions options_;
  mutable Mutex mu_;
  std::unordered_map<std::string, Entry> cache_ VISA_GUARDED_BY(mu_);
  std::list<std::string> lru_ VISA_GUARDED_BY(mu_);  // front = most recent
  FetcherStats stats_ VISA_GUARDED_BY(mu_);
  std::deque<std::vector<std::string>> queue_ VISA_GUARDED_BY(mu_);
  bool busy_ VISA_GUARDED_BY(mu_) = false;
  bool stop_ VISA_GUARDED_BY(mu_) = false;
  CondVar cv_;
  std::thread worker_;
};

}  // namespace visa::trainer

#endif  // VISA_TRAINER_AUDIT_FETCHER_H_

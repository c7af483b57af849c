// The read path of BatchGetAudits: audits as serialized visa.v1.AuditRecord messages, kept by
// key in front of storage::Bank::BatchGet. A trainer asks for the same audits every epoch;
// a hit costs a hash lookup and a copy of the record's bytes instead of SQLite's lookup, the
// record's decoding, ToProto and serialization (about three quarters of a 64-key call's CPU
// before this cache).
//
//   AuditRecordCache cache(bank, 256 << 20);
//   StatusOr<std::string> wire = cache.BatchGetResponse(keys);  // a BatchGetAuditsResponse
//   wire = cache.BatchGetResponse(keys, v1::AUDIT_VIEW_TRAINING);  // records in that view
//
// Freshness: each shard's entries belong to the shard's Bank::ChangeStamp when they were read;
// when the stamp moves (any commit to the shard: at once for this process's writes, within
// storage::kChangeStampPeriod for another process's) the shard's entries are dropped before
// the next lookup. An answer is therefore never older than the bank's own reads. Entries read
// while the stamp moved are not kept. Absent keys are never cached.
//
// Each entry holds the record serialized in both views (proto_convert/audit_view.h), the training
// view about a sixth of the full one.
//
// Memory: at most max_bytes of record bytes (both views) in all (plus the keys and hash-table
// overhead, about 100 bytes an entry); a shard over its share (max_bytes / shard count) is emptied
// and refills. max_bytes = 0 keeps nothing (every call reads the bank).
//
// Errors: the bank's (UNAVAILABLE when busy, DATA_LOSS ...); keys are not validated here.
// Ownership: borrows the bank, which must outlive the cache. Thread safety: safe from any
// number of threads (a mutex per shard, held only for lookups and inserts, not bank reads).
#ifndef VISA_SERVER_AUDIT_RECORD_CACHE_H_
#define VISA_SERVER_AUDIT_RECORD_CACHE_H_

#include <atomic>
#include <cstdint>
#include <memory>
#include <string>
#include <unordered_map>
#include <vector>

#include "core/status.h"
#include "storage/bank.h"
#include "visa/v1/audit_service.pb.h"

namespace visa::server {

class AuditRecordCache {
 public:
  AuditRecordCache(const storage::Bank* bank, int64_t max_bytes);
  ~AuditRecordCache();
  AuditRecordCache(const AuditRecordCache&) = delete;
  AuditRecordCache& operator=(const AuditRecordCache&) = delete;

  // The serialized visa.v1.BatchGetAuditsResponse for `keys`: the records found in request
  // order (duplicates kept), then the keys without an audit, then the keys whose audit does not
  // decode (never cached), in request order: byte for byte
  // what serializing Bank::BatchGet's answer through ToProto and InView(view) gives. `view`
  // must be a known value (CheckView).
  StatusOr<std::string> BatchGetResponse(const std::vector<std::string>& keys,
                                         v1::AuditView view = v1::AUDIT_VIEW_FULL);

  struct Counters {
    int64_t hits = 0;
    int64_t misses = 0;   // keys read from the bank (found or not)
    int64_t dropped = 0;  // times a shard's entries were dropped (stamp moved or shard full)
    int64_t bytes = 0;    // record bytes held now
  };
  Counters counters() const;

 private:
  struct Entry;
  struct Shard;
  const storage::Bank* const bank_;
  const int64_t max_bytes_per_shard_;
  std::vector<std::unique_ptr<Shard>> shards_;
  std::atomic<int64_t> hits_{0}, misses_{0}, dropped_{0};
};

}  // namespace visa::server

#endif  // VISA_SERVER_AUDIT_RECORD_CACHE_H_

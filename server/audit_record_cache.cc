#include "server/audit_record_cache.h"

#include "core/mutex.h"
#include "core/shard.h"
#include "core/view_key.h"
#include "proto_convert/audit_view.h"
#include "proto_convert/proto_convert.h"
#include "visa/v1/audit_service.pb.h"

namespace visa::server {
namespace {

// Wire tags of BatchGetAuditsResponse: field 1 (records) and 2 (missing_keys), both
// length-delimited (wire type 2).
constexpr char kRecordsTag = (1 << 3) | 2;
constexpr char kMissingKeysTag = (2 << 3) | 2;
constexpr char kUnreadableTag = (3 << 3) | 2;

void AppendVarint(uint64_t v, std::string* out) {
  while (v >= 0x80) {
    out->push_back(static_cast<char>((v & 0x7f) | 0x80));
    v >>= 7;
  }
  out->push_back(static_cast<char>(v));
}

void AppendField(char tag, std::string_view bytes, std::string* out) {
  out->push_back(tag);
  AppendVarint(bytes.size(), out);
  out->append(bytes);
}

}  // namespace

// One record, serialized in each view.
struct AuditRecordCache::Entry {
  std::string full, training;
  const std::string& In(v1::AuditView view) const {
    return view == v1::AUDIT_VIEW_TRAINING ? training : full;
  }
  int64_t bytes() const { return static_cast<int64_t>(full.size() + training.size()); }
};

struct AuditRecordCache::Shard {
  Mutex mu;
  // The entries belong to this Bank::ChangeStamp (both start at 0).
  uint64_t stamp VISA_GUARDED_BY(mu) = 0;
  // audit key -> serialized record. Shared: a call still copying a record out keeps it alive
  // after the shard drops it.
  std::unordered_map<std::string, std::shared_ptr<const Entry>> records VISA_GUARDED_BY(mu);
  int64_t bytes VISA_GUARDED_BY(mu) = 0;  // sum of the entries' sizes

  // Empties the shard; counts a drop when it held something.
  void Drop(std::atomic<int64_t>* dropped) VISA_REQUIRES(mu) {
    if (!records.empty()) ++*dropped;
    records.clear();
    bytes = 0;
  }
};

AuditRecordCache::AuditRecordCache(const storage::Bank* bank, int64_t max_bytes)
    : bank_(bank), max_bytes_per_shard_(max_bytes / std::max<int64_t>(1, bank->shard_count())) {
  for (uint32_t i = 0; i < bank->shard_count(); ++i) shards_.push_back(std::make_unique<Shard>());
}

AuditRecordCache::~AuditRecordCache() = default;

StatusOr<std::string> AuditRecordCache::BatchGetResponse(const std::vector<std::string>& keys,
                                                         v1::AuditView view) {
  const uint32_t n_shards = bank_->shard_count();
  std::vector<uint32_t> shard_of(keys.size());
  std::vector<std::vector<size_t>> by_shard(n_shards);
  for (size_t i = 0; i < keys.size(); ++i) {
    shard_of[i] = ShardOfAuditKey(keys[i], n_shards);
    by_shard[shard_of[i]].push_back(i);
  }
  // The records found, by request index (null = not found (yet)).
  std::vector<std::shared_ptr<const Entry>> found(keys.size());
  std::vector<uint64_t> stamp_read(n_shards, 0);
  std::vector<bool> unreadable_at(keys.size(), false);
  std::vector<std::string> miss_keys;
  std::vector<size_t> miss_index;
  std::vector<std::string> unreadable;  // serialized visa.v1.UnreadableAudit, in request order
  for (uint32_t sh = 0; sh < n_shards; ++sh) {
    if (by_shard[sh].empty()) continue;
    // The stamp is read before the bank is: whatever the bank returns is at least this new.
    const uint64_t stamp = bank_->ChangeStamp(sh);
    stamp_read[sh] = stamp;
    Shard& s = *shards_[sh];
    MutexLock lock(&s.mu);
    if (s.stamp != stamp) {
      s.Drop(&dropped_);
      s.stamp = stamp;
    }
    for (size_t i : by_shard[sh]) {
      auto it = s.records.find(keys[i]);
      if (it != s.records.end()) {
        found[i] = it->second;
      } else {
        miss_keys.push_back(keys[i]);
        miss_index.push_back(i);
      }
    }
  }
  hits_ += static_cast<int64_t>(keys.size() - miss_keys.size());
  misses_ += static_cast<int64_t>(miss_keys.size());

  if (!miss_keys.empty()) {
    StatusOr<storage::BatchGetResult> r = bank_->BatchGet(miss_keys);
    if (!r.ok()) return r.status();
    // Bank::BatchGet returns the found records in request order: walk both in step.
    size_t next = 0, next_unreadable = 0;
    for (size_t m = 0; m < miss_keys.size(); ++m) {
      if (next_unreadable < r->unreadable.size() &&
          r->unreadable[next_unreadable].audit_key == miss_keys[m]) {
        v1::UnreadableAudit u;
        u.set_audit_key(miss_keys[m]);
        u.set_error(r->unreadable[next_unreadable].status.message());
        ++next_unreadable;
        unreadable_at[miss_index[m]] = true;
        unreadable.push_back(u.SerializeAsString());
        continue;
      }
      // An instance key's record may be its chosen view's ("X#v2").
      if (next >= r->found.size() || (r->found[next].key() != miss_keys[m] &&
                                      InstanceKeyOfKey(r->found[next].key()) != miss_keys[m])) {
        continue;  // absent
      }
      v1::AuditRecord pb;
      proto_convert::ToProto(std::move(r->found[next]), &pb);
      ++next;
      auto entry = std::make_shared<Entry>();
      pb.SerializeToString(&entry->full);
      proto_convert::InView(pb, v1::AUDIT_VIEW_TRAINING).SerializeToString(&entry->training);
      found[miss_index[m]] = entry;
      if (max_bytes_per_shard_ <= 0) continue;
      const uint32_t sh = shard_of[miss_index[m]];
      Shard& s = *shards_[sh];
      MutexLock lock(&s.mu);
      // Kept only if no commit happened between the stamp and now, as far as we can tell.
      if (s.stamp != stamp_read[sh] || bank_->ChangeStamp(sh) != s.stamp) continue;
      const int64_t size = entry->bytes();
      if (s.bytes + size > max_bytes_per_shard_) {
        s.Drop(&dropped_);
        if (size > max_bytes_per_shard_) continue;
      }
      if (s.records.emplace(miss_keys[m], std::move(entry)).second) s.bytes += size;
    }
  }

  size_t total = 0;
  for (size_t i = 0; i < keys.size(); ++i)
    total += 6 + (found[i] ? found[i]->In(view).size() : keys[i].size());
  std::string wire;
  wire.reserve(total);
  for (const auto& entry : found) {
    if (entry) AppendField(kRecordsTag, entry->In(view), &wire);
  }
  for (size_t i = 0; i < keys.size(); ++i) {
    if (!found[i] && !unreadable_at[i]) AppendField(kMissingKeysTag, keys[i], &wire);
  }
  for (const std::string& u : unreadable) AppendField(kUnreadableTag, u, &wire);
  return wire;
}

AuditRecordCache::Counters AuditRecordCache::counters() const {
  Counters c;
  c.hits = hits_.load();
  c.misses = misses_.load();
  c.dropped = dropped_.load();
  for (const auto& s : shards_) {
    MutexLock lock(&s->mu);
    c.bytes += s->bytes;
  }
  return c;
}

}  // namespace visa::server

// Bank reads: point and batch lookups, listing in key order across shards, counts, the
// diagnostics, runs and integrity checks. Every read uses a pooled read-only connection.
#include <algorithm>
#include <map>
#include <queue>
#include <set>

#include "core/view_key.h"
#include "storage/bank.h"
#include "storage/bank_impl.h"
#include "storage/row_codec.h"

namespace visa::storage {

namespace {

constexpr int kMaxPageSize = 10000;
constexpr int kScanChunk = 256;  // records per shard per query when scanning

// SQL for audits matching `f` after key ?1, ordered by key, at most ?7. Built only from
// constant fragments: every value is a bound parameter.
// One record per instance: the chosen audit's row, ordered by its instance key (chosen_of); with
// all_views every audited row by audit key.
std::string FilteredSql(const std::string& select, const ListFilter& f) {
  const char* order = f.all_views ? "audit_key" : "chosen_of";
  std::string sql = select + (f.all_views ? " WHERE status IS NOT NULL AND audit_key > ?1"
                                          : " WHERE chosen_of > ?1 AND status IS NOT NULL");
  if (!f.scene_token.empty()) sql += " AND scene_token = ?2";
  if (!f.sample_token.empty()) sql += " AND sample_token = ?3";
  if (f.status) sql += " AND status = ?4";
  if (f.audited_class) sql += " AND cls = ?5";
  if (f.annotation_class) sql += " AND annotation_class = ?6";
  return sql + " ORDER BY " + order + " LIMIT ?7";
}

void BindFiltered(Stmt& s, const ListFilter& f, const std::string& after, int limit) {
  s.BindText(1, after);
  if (!f.scene_token.empty()) s.BindText(2, f.scene_token);
  if (!f.sample_token.empty()) s.BindText(3, f.sample_token);
  if (f.status) s.BindInt(4, static_cast<int>(*f.status));
  if (f.audited_class) s.BindInt(5, Index(*f.audited_class));
  if (f.annotation_class) s.BindInt(6, Index(*f.annotation_class));
  s.BindInt(7, limit);
}

}  // namespace

std::string EncodePageToken(const std::string& last_key) { return "v1:" + last_key; }

StatusOr<std::string> DecodePageToken(std::string_view token) {
  if (token.substr(0, 3) != "v1:" || token.size() == 3) {
    return Status::InvalidArgument("page_token: not a token returned by List");
  }
  return std::string(token.substr(3));
}

StatusOr<AuditRecord> Bank::Impl::Lookup(Connection& c, std::string_view key, bool row_of_key) {
  // A view key names its row; an instance key its chosen audit (bank_views.cc), or its own row
  // with row_of_key.
  static const std::string kView =
      internal::SelectRecordSql() + " WHERE audit_key = ?1 AND status IS NOT NULL";
  static const std::string kInstance =
      internal::SelectRecordSql() + " WHERE chosen_of = ?1 AND status IS NOT NULL";
  Stmt s = c.Prepare(row_of_key || InstanceKeyOfKey(key).size() != key.size() ? kView : kInstance);
  s.BindText(1, key);
  StepResult r = s.Step();
  if (r == StepResult::kError) return s.error("get audit");
  if (r == StepResult::kDone)
    return Status::NotFound("no audit for key '" + std::string(key) + "'");
  return internal::ReadRecord(s);
}

StatusOr<AuditRecord> Bank::GetAudit(std::string_view key) const {
  if (key.empty()) return Status::InvalidArgument("key: empty");
  auto c = impl_->Reader(impl_->ShardIndexOf(key));
  if (!c.ok()) return c.status();
  return Impl::Lookup(**c, key);
}

StatusOr<BatchGetResult> Bank::BatchGet(const std::vector<std::string>& keys) const {
  return impl_->LookupMany(keys, /*row_of_key=*/false);
}

StatusOr<BatchGetResult> Bank::Impl::LookupMany(const std::vector<std::string>& keys,
                                                bool row_of_key) const {
  std::vector<std::vector<size_t>> by_shard(n);
  for (size_t i = 0; i < keys.size(); ++i) {
    if (keys[i].empty()) {
      return Status::InvalidArgument("keys[" + std::to_string(i) + "]: empty");
    }
    by_shard[ShardIndexOf(keys[i])].push_back(i);
  }
  std::vector<std::optional<AuditRecord>> got(keys.size());
  std::vector<Status> unreadable(keys.size());
  for (uint32_t sh = 0; sh < n; ++sh) {
    if (by_shard[sh].empty()) continue;
    auto c = Reader(sh);
    if (!c.ok()) return c.status();
    for (size_t i : by_shard[sh]) {
      StatusOr<AuditRecord> r = Lookup(**c, keys[i], row_of_key);
      if (r.ok()) {
        got[i] = std::move(r).value();
      } else if (r.status().code() == StatusCode::kDataLoss) {
        unreadable[i] = r.status();  // this key's row: the others are read
      } else if (r.status().code() != StatusCode::kNotFound) {
        return r.status();
      }
    }
  }
  BatchGetResult out;
  for (size_t i = 0; i < keys.size(); ++i) {
    if (got[i]) {
      out.found.push_back(std::move(*got[i]));
    } else if (!unreadable[i].ok()) {
      out.unreadable.push_back({keys[i], std::move(unreadable[i])});
    } else {
      out.missing.push_back(keys[i]);
    }
  }
  return out;
}

StatusOr<ListPage> Bank::List(const ListFilter& filter, std::string_view page_token,
                              int page_size) const {
  if (page_size < 1 || page_size > kMaxPageSize) {
    return Status::InvalidArgument("page_size: must be in [1, " + std::to_string(kMaxPageSize) +
                                   "]");
  }
  std::string after;
  if (!page_token.empty()) {
    StatusOr<std::string> k = DecodePageToken(page_token);
    if (!k.ok()) return k.status();
    after = std::move(k).value();
  }
  // Keys first (index only), merged across shards; then the records of the page.
  const std::string sql = FilteredSql(
      filter.all_views ? "SELECT audit_key FROM items" : "SELECT chosen_of FROM items", filter);
  std::vector<std::string> keys;
  for (uint32_t sh = 0; sh < impl_->n; ++sh) {
    if (!impl_->Usable(sh)) continue;
    auto c = impl_->Reader(sh);
    if (!c.ok()) return c.status();
    Stmt s = (*c)->Prepare(sql);
    BindFiltered(s, filter, after, page_size + 1);
    StepResult r;
    while ((r = s.Step()) == StepResult::kRow) keys.push_back(s.Text(0));
    if (r == StepResult::kError) return s.error("list");
  }
  std::sort(keys.begin(), keys.end());
  bool more = static_cast<int>(keys.size()) > page_size;
  if (more) keys.resize(page_size);
  StatusOr<BatchGetResult> recs = impl_->LookupMany(keys, /*row_of_key=*/filter.all_views);
  if (!recs.ok()) return recs.status();
  ListPage page;
  page.records = std::move(recs->found);  // a key deleted meanwhile is simply skipped
  page.unreadable = std::move(recs->unreadable);
  if (more && !keys.empty()) page.next_page_token = EncodePageToken(keys.back());
  return page;
}

Status Bank::ForEachAudit(const ListFilter& filter,
                          const std::function<Status(const AuditRecord&)>& fn,
                          const std::function<Status(const UnreadableRecord&)>& unreadable) const {
  const std::string sql = FilteredSql(internal::SelectRecordSql(), filter);
  // The key the scan is ordered by: the instance key of a chosen record (its audit key may be a
  // view key), or the audit key with all_views.
  const auto OrderKey = [&filter](const std::string& audit_key) {
    return filter.all_views ? audit_key : std::string(InstanceKeyOfKey(audit_key));
  };
  struct Cursor {
    std::vector<AuditRecord> buf;
    size_t pos = 0;
    std::string last;
    bool exhausted = false;
  };
  std::vector<Cursor> cur(impl_->n);
  // The shard's next chunk; a chunk of only unreadable records reads on to the next one.
  auto fill = [&](uint32_t sh) -> Status {
    Cursor& c = cur[sh];
    c.buf.clear();
    c.pos = 0;
    auto conn = impl_->Reader(sh);
    if (!conn.ok()) return conn.status();
    while (c.buf.empty() && !c.exhausted) {
      Stmt s = (*conn)->Prepare(sql);
      BindFiltered(s, filter, c.last, kScanChunk);
      StepResult r;
      int rows = 0;
      while ((r = s.Step()) == StepResult::kRow) {
        ++rows;
        std::string key = s.Text(0);
        StatusOr<AuditRecord> rec = internal::ReadRecord(s);
        c.last = OrderKey(key);
        if (rec.ok()) {
          c.buf.push_back(std::move(rec).value());
        } else if (!unreadable || rec.status().code() != StatusCode::kDataLoss) {
          return rec.status();
        } else {
          VISA_RETURN_IF_ERROR(unreadable({std::move(key), rec.status()}));
        }
      }
      if (r == StepResult::kError) return s.error("scan");
      if (rows < kScanChunk) c.exhausted = true;
    }
    return Status::Ok();
  };
  using Entry = std::pair<std::string, uint32_t>;  // key at the head of a shard's buffer
  std::priority_queue<Entry, std::vector<Entry>, std::greater<>> heap;
  for (uint32_t sh = 0; sh < impl_->n; ++sh) {
    if (!impl_->Usable(sh)) continue;
    VISA_RETURN_IF_ERROR(fill(sh));
    if (!cur[sh].buf.empty()) heap.push({OrderKey(cur[sh].buf[0].key()), sh});
  }
  while (!heap.empty()) {
    uint32_t sh = heap.top().second;
    heap.pop();
    Cursor& c = cur[sh];
    VISA_RETURN_IF_ERROR(fn(c.buf[c.pos]));
    if (++c.pos == c.buf.size()) {
      if (c.exhausted) continue;
      VISA_RETURN_IF_ERROR(fill(sh));
    }
    if (c.pos < c.buf.size()) heap.push({OrderKey(c.buf[c.pos].key()), sh});
  }
  return Status::Ok();
}

namespace {

StatusOr<std::vector<AuditRecord>> CollectAudits(const Bank& bank, const ListFilter& f) {
  std::vector<AuditRecord> out;
  VISA_RETURN_IF_ERROR(bank.ForEachAudit(f, [&out](const AuditRecord& r) {
    out.push_back(r);
    return Status::Ok();
  }));
  return out;
}

}  // namespace

StatusOr<std::vector<AuditRecord>> Bank::AuditsOfSample(std::string_view sample_token) const {
  if (sample_token.empty()) return Status::InvalidArgument("sample_token: empty");
  ListFilter f;
  f.sample_token = std::string(sample_token);
  return CollectAudits(*this, f);
}

StatusOr<std::vector<AuditRecord>> Bank::AuditsOfScene(std::string_view scene_token) const {
  if (scene_token.empty()) return Status::InvalidArgument("scene_token: empty");
  ListFilter f;
  f.scene_token = std::string(scene_token);
  return CollectAudits(*this, f);
}

StatusOr<int64_t> Bank::CountAudits() const {
  int64_t total = 0;
  for (uint32_t sh = 0; sh < impl_->n; ++sh) {
    if (!impl_->Usable(sh)) continue;
    auto c = impl_->Reader(sh);
    if (!c.ok()) return c.status();
    StatusOr<int64_t> v = (*c)->QueryInt("SELECT count(*) FROM items WHERE status IS NOT NULL");
    if (!v.ok()) return v.status();
    total += *v;
  }
  return total;
}

StatusOr<StateCounts> Bank::CountsByState() const {
  StateCounts counts;
  for (uint32_t sh = 0; sh < impl_->n; ++sh) {
    if (!impl_->Usable(sh)) continue;
    auto c = impl_->Reader(sh);
    if (!c.ok()) return c.status();
    Stmt s = (*c)->Prepare("SELECT state, count(*) FROM items GROUP BY state");
    StepResult r;
    while ((r = s.Step()) == StepResult::kRow) {
      int64_t n = s.Int(1);
      switch (s.Int(0)) {
        case 0:
          counts.pending += n;
          break;
        case 1:
          counts.leased += n;
          break;
        case 2:
          counts.done += n;
          break;
        case 3:
          counts.failed += n;
          break;
        case 4:
          counts.held += n;
          break;
        default:
          return Status::DataLoss("unknown crop state in " + (*c)->path());
      }
    }
    if (r == StepResult::kError) return s.error("count states");
  }
  return counts;
}

StatusOr<ItemInfo> Bank::GetItem(std::string_view key) const {
  if (key.empty()) return Status::InvalidArgument("key: empty");
  auto c = impl_->Reader(impl_->ShardIndexOf(key));
  if (!c.ok()) return c.status();
  Stmt s = (*c)->Prepare(
      "SELECT state, attempts, error, lease_expiry_ms, status IS NOT NULL, "
      "EXISTS(SELECT 1 FROM images WHERE item_id = items.id) FROM items WHERE audit_key = ?1");
  s.BindText(1, key);
  StepResult r = s.Step();
  if (r == StepResult::kError) return s.error("get item");
  if (r == StepResult::kDone)
    return Status::NotFound("no crop with key '" + std::string(key) + "'");
  int64_t st = s.Int(0);
  if (st < 0 || st > 4) return Status::DataLoss("bad state of '" + std::string(key) + "'");
  ItemInfo info;
  info.audit_key = std::string(key);
  info.state = static_cast<CropState>(st);
  info.attempts = static_cast<int>(s.Int(1));
  info.last_error = s.Text(2);
  info.lease_expiry_unix_ms = s.IsNull(3) ? 0 : s.Int(3);
  info.has_audit = s.Int(4) != 0;
  info.has_image = s.Int(5) != 0;
  return info;
}

namespace {

// The figures' columns of a row (status, annotation_class, cls, confidence, confusion_mask,
// visibility, reliability from column 0) as a record holding only what AccumulateAudit reads.
StatusOr<AuditRecord> DecodeStatsRow(const Stmt& s, const std::string& path) {
  AuditRecord a;
  int64_t status = s.Int(0), ann = s.Int(1), cls = s.Int(2), vis = s.Int(5);
  if (status < 0 || status > 3) return Status::DataLoss("bad status in " + path);
  a.status = static_cast<AuditStatus>(status);
  if (!s.IsNull(1) && ann >= 0 && ann < kNumObjectClasses) {
    a.crop.annotation_class = ObjectClassAt(static_cast<int>(ann));
  }
  if (!s.IsNull(2) && cls >= 0 && cls < kNumObjectClasses) {
    a.audit.cls = ObjectClassAt(static_cast<int>(cls));
  }
  a.audit.confidence = s.OptDouble(3);
  if (!s.IsNull(4)) {
    std::vector<Confusion> list;
    for (int k = 0; k < kNumObjectClasses; ++k) {
      if ((s.Int(4) >> k) & 1) list.push_back({ObjectClassAt(k), 0});
    }
    a.audit.confusions = std::move(list);
  }
  if (!s.IsNull(5) && vis >= 0 && vis <= 2) a.audit.visibility = static_cast<Visibility>(vis);
  a.audit.reliability = s.OptDouble(6);
  return a;
}

}  // namespace

StatusOr<BankStats> Bank::Stats() const {
  BankStats stats;
  StatusOr<StateCounts> counts = CountsByState();
  if (!counts.ok()) return counts.status();
  stats.pending = counts->pending;
  stats.leased = counts->leased;
  stats.done = counts->done;
  stats.failed = counts->failed;
  stats.reaudits.held = counts->held;
  std::set<std::string> scenes, audited_scenes;
  for (uint32_t sh = 0; sh < impl_->n; ++sh) {
    if (!impl_->Usable(sh)) continue;
    auto c = impl_->Reader(sh);
    if (!c.ok()) return c.status();
    {
      Stmt s = (*c)->Prepare(
          "SELECT scene_token, max(status IS NOT NULL) FROM items GROUP BY scene_token");
      StepResult r;
      while ((r = s.Step()) == StepResult::kRow) {
        scenes.insert(s.Text(0));
        if (s.Int(1)) audited_scenes.insert(s.Text(0));
      }
      if (r == StepResult::kError) return s.error("count scenes");
    }
    // Instances with an audited view k >= 1, and how many such audits (the extra VLM calls).
    std::map<std::string, int64_t> reaudited;
    {
      Stmt q = (*c)->Prepare(
          "SELECT instance_key, count(*) FROM items WHERE view_rank >= 1 AND status IS NOT NULL "
          "AND instance_key IS NOT NULL GROUP BY instance_key");
      StepResult r;
      while ((r = q.Step()) == StepResult::kRow) reaudited[q.Text(0)] = q.Int(1);
      if (r == StepResult::kError) return q.error("count re-audits");
    }
    for (const auto& [key, n] : reaudited) {
      ++stats.reaudits.reaudited;
      stats.reaudits.extra_audits += n;
    }
    static const std::string kColumns =
        "status, annotation_class, cls, confidence, confusion_mask, visibility, reliability";
    static const std::string kChosen =
        "SELECT " + kColumns + ", chosen_of, view_rank FROM items WHERE chosen_of IS NOT NULL";
    static const std::string kView0 =
        "SELECT " + kColumns + " FROM items WHERE audit_key = ?1 AND status IS NOT NULL";
    Stmt s = (*c)->Prepare(kChosen);
    StepResult r;
    while ((r = s.Step()) == StepResult::kRow) {
      StatusOr<AuditRecord> a = DecodeStatsRow(s, (*c)->path());
      if (!a.ok()) return a.status();
      AccumulateAudit(*a, &stats);
      const std::string instance = s.Text(7);
      const int rank = static_cast<int>(s.Int(8));
      if (reaudited.count(instance) == 0 && rank == 0) {
        AccumulateReaudit(*a, &*a, /*reaudited=*/false, rank, &stats.reaudits);
        continue;
      }
      Stmt q = (*c)->Prepare(kView0);
      q.BindText(1, instance);
      StepResult qr = q.Step();
      if (qr == StepResult::kError) return q.error("read view 0 for stats");
      std::optional<AuditRecord> before;
      if (qr == StepResult::kRow) {
        StatusOr<AuditRecord> b = DecodeStatsRow(q, (*c)->path());
        if (!b.ok()) return b.status();
        before = std::move(b).value();
      }
      AccumulateReaudit(*a, before ? &*before : nullptr, reaudited.count(instance) > 0, rank,
                        &stats.reaudits);
    }
    if (r == StepResult::kError) return s.error("read audits for stats");
  }
  stats.scenes_total = static_cast<int64_t>(scenes.size());
  stats.scenes_audited = static_cast<int64_t>(audited_scenes.size());
  StatusOr<std::vector<RunInfo>> runs = Runs();
  if (!runs.ok()) return runs.status();
  stats.runs = static_cast<int64_t>(runs->size());
  return stats;
}

StatusOr<std::vector<RunInfo>> Bank::Runs() const {
  // Every shard holds every run; the first usable one answers.
  uint32_t first = 0;
  while (first + 1 < impl_->n && !impl_->Usable(first)) ++first;
  auto c = impl_->Reader(first);
  if (!c.ok()) return c.status();
  Stmt s = (*c)->Prepare(
      "SELECT run_id, model, endpoint, prompt_version, started_ms, ended_ms, enqueued, committed, "
      "failed FROM runs ORDER BY started_ms, run_id");
  std::vector<RunInfo> out;
  StepResult r;
  while ((r = s.Step()) == StepResult::kRow) {
    RunInfo info;
    info.run_id = s.Text(0);
    info.model = s.Text(1);
    info.endpoint = s.Text(2);
    info.prompt_version = s.Text(3);
    info.started_unix_ms = s.Int(4);
    info.ended_unix_ms = s.IsNull(5) ? 0 : s.Int(5);
    info.enqueued = s.Int(6);
    info.committed = s.Int(7);
    info.failed = s.Int(8);
    out.push_back(std::move(info));
  }
  if (r == StepResult::kError) return s.error("list runs");
  return out;
}

Status Bank::CheckShardIntegrity(uint32_t sh, bool quick) const {
  if (sh >= impl_->n) return Status::InvalidArgument("shard: out of range");
  auto c = impl_->Reader(sh);
  if (!c.ok()) return c.status();
  Stmt s = (*c)->Prepare(quick ? "PRAGMA quick_check" : "PRAGMA integrity_check");
  std::string problems;
  StepResult r;
  while ((r = s.Step()) == StepResult::kRow) {
    std::string line = s.Text(0);
    if (line != "ok" && problems.size() < 1000) problems += (problems.empty() ? "" : "; ") + line;
  }
  if (r == StepResult::kError) return s.error("integrity check");
  if (!problems.empty()) return Status::DataLoss((*c)->path() + ": " + problems);
  return Status::Ok();
}

Status Bank::CheckIntegrity() const {
  for (uint32_t sh = 0; sh < impl_->n; ++sh) {
    if (!impl_->Usable(sh)) continue;
    VISA_RETURN_IF_ERROR(CheckShardIntegrity(sh, /*quick=*/false));
  }
  return Status::Ok();
}

}  // namespace visa::storage

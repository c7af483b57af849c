// Salvage reads: every audit of a shard that can still be read, row range by row range, so that
// a damaged page loses the rows on it and no more (`visa merge --salvage`; bank.h).
#include <algorithm>
#include <map>
#include <set>

#include "storage/bank.h"
#include "storage/bank_impl.h"
#include "storage/row_codec.h"

namespace visa::storage {
namespace {

constexpr int64_t kSalvageChunk = 4096;  // row ids per range query

// What the shard's indexes still say, read on pages of their own: the key of each row id (the
// UNIQUE index of audit_key) and the row ids holding an audit (items_lease: done or failed).
struct IndexView {
  std::map<int64_t, std::string> key_of;
  std::set<int64_t> audited;
  bool audited_whole = true;  // items_lease was read to its end
  int64_t max_id = 0;
};

IndexView ReadIndexes(Connection& c) {
  IndexView v;
  {
    Stmt s = c.Prepare("SELECT id, audit_key FROM items INDEXED BY sqlite_autoindex_items_1");
    while (s.Step() == StepResult::kRow) {
      v.key_of[s.Int(0)] = s.Text(1);
      v.max_id = std::max(v.max_id, s.Int(0));
    }
  }
  Stmt s = c.Prepare("SELECT id FROM items INDEXED BY items_lease WHERE state IN (2, 3)");
  StepResult r;
  while ((r = s.Step()) == StepResult::kRow) {
    v.audited.insert(s.Int(0));
    v.max_id = std::max(v.max_id, s.Int(0));
  }
  v.audited_whole = r == StepResult::kDone;
  return v;
}

// Reads one shard's audits through `c`, row range by row range.
class ShardSalvager {
 public:
  ShardSalvager(Connection& c, const std::function<Status(const AuditRecord&)>& fn,
                const std::function<Status(const UnreadableRecord&)>& unreadable)
      : c_(c), fn_(fn), unreadable_(unreadable) {
    sql_ = internal::SelectRecordSql();
    sql_.insert(sql_.rfind(" FROM items"), ", id");
    sql_ += " WHERE id >= ?1 AND id < ?2 AND status IS NOT NULL ORDER BY id";
  }

  Status Run(LostRows* lost) {
    const IndexView index = ReadIndexes(c_);
    int64_t end = index.max_id + 1;
    bool end_known = false;  // the table's rightmost path read: no row id past `end`
    {
      Stmt s = c_.Prepare("SELECT max(id) FROM items");
      const StepResult r = s.Step();
      if (r == StepResult::kRow) {
        end = std::max(end, s.Int(0) + 1);
        end_known = true;
      } else if (r == StepResult::kError) {
        Status e = s.error("read the last row id");
        if (e.code() != StatusCode::kDataLoss) return e;
        NoteWhy(e);
      }
    }
    // Past `end` when it is not known: on while a range still gives rows (a damaged last page
    // refuses every range after it, so refusals alone do not go on).
    bool progressed = true;
    for (int64_t lo = 1; lo < end || (!end_known && progressed); lo += kSalvageChunk) {
      const size_t before = read_.size();
      VISA_RETURN_IF_ERROR(
          Read(lo, end_known ? std::min(end, lo + kSalvageChunk) : lo + kSalvageChunk));
      progressed = read_.size() != before;
    }
    lost->shard_path = c_.path();
    lost->why = why_;
    int64_t refused = 0;
    for (const auto& [lo, hi] : refused_) refused += hi - lo;
    const auto refused_id = [&](int64_t id) {
      auto it = refused_.upper_bound(id);
      return it != refused_.begin() && id < std::prev(it)->second;
    };
    if (index.audited_whole) {
      for (int64_t id : index.audited) {
        if (read_.count(id) || !refused_id(id)) continue;
        ++lost->audits;
        auto k = index.key_of.find(id);
        if (k != index.key_of.end()) lost->keys.push_back(k->second);
      }
    } else {
      lost->exact = false;
      lost->audits = refused;
      for (const auto& [id, key] : index.key_of) {
        if (refused_id(id)) lost->keys.push_back(key);
      }
    }
    return Status::Ok();
  }

 private:
  // The audited rows with lo <= id < hi. Where SQLite refuses (DATA_LOSS), the rest of the range
  // is split in two and each half read, down to single row ids, which are then refused.
  Status Read(int64_t lo, int64_t hi) {
    Stmt s = c_.Prepare(sql_);
    s.BindInt(1, lo);
    s.BindInt(2, hi);
    const int id_col = s.ColumnCount() - 1;
    int64_t next = lo;
    StepResult r;
    while ((r = s.Step()) == StepResult::kRow) {
      const int64_t id = s.Int(id_col);
      next = id + 1;
      read_.insert(id);
      StatusOr<AuditRecord> rec = internal::ReadRecord(s);
      if (rec.ok()) {
        VISA_RETURN_IF_ERROR(fn_(*rec));
      } else if (rec.status().code() == StatusCode::kDataLoss) {
        VISA_RETURN_IF_ERROR(unreadable_({s.Text(0), rec.status()}));
      } else {
        return rec.status();
      }
    }
    if (r == StepResult::kDone) return Status::Ok();
    Status e = s.error("salvage rows " + std::to_string(next) + ".." + std::to_string(hi - 1));
    if (e.code() != StatusCode::kDataLoss) return e;
    s.Reset();  // the halves below borrow this same cached statement
    NoteWhy(e);
    if (hi - next <= 1) {
      if (next < hi) refused_[next] = hi;
      return Status::Ok();
    }
    const int64_t mid = next + (hi - next) / 2;
    VISA_RETURN_IF_ERROR(Read(next, mid));
    return Read(mid, hi);
  }

  // Keeps SQLite's words of the first refusal: "<what>: <message> (<file>) ..." -> <message>.
  void NoteWhy(const Status& e) {
    if (!why_.empty()) return;
    const std::string& m = e.message();
    const size_t from = m.find(": ") + 2;
    why_ = m.substr(from, m.find(" (", from) - from);
  }

  Connection& c_;
  const std::function<Status(const AuditRecord&)>& fn_;
  const std::function<Status(const UnreadableRecord&)>& unreadable_;
  std::string sql_;
  std::set<int64_t> read_;
  std::map<int64_t, int64_t> refused_;  // [first, end) of each row id range refused
  std::string why_;
};

}  // namespace

Status Bank::SalvageAudits(const std::function<Status(const AuditRecord&)>& fn,
                           const std::function<Status(const UnreadableRecord&)>& unreadable,
                           const std::function<Status(const LostRows&)>& lost) const {
  for (uint32_t sh = 0; sh < impl_->n; ++sh) {
    if (!impl_->Usable(sh)) continue;
    auto c = impl_->Reader(sh);
    if (!c.ok()) return c.status();
    LostRows shard_lost;
    VISA_RETURN_IF_ERROR(ShardSalvager(**c, fn, unreadable).Run(&shard_lost));
    if (shard_lost.audits > 0 || !shard_lost.why.empty()) VISA_RETURN_IF_ERROR(lost(shard_lost));
  }
  return Status::Ok();
}

StatusOr<int64_t> Bank::CountAuditsSalvaging() const {
  int64_t total = 0;
  for (uint32_t sh = 0; sh < impl_->n; ++sh) {
    if (!impl_->Usable(sh)) continue;
    auto c = impl_->Reader(sh);
    if (!c.ok()) return c.status();
    for (const char* sql :
         {"SELECT count(*) FROM items WHERE status IS NOT NULL",
          "SELECT count(*) FROM items INDEXED BY items_lease WHERE state IN (2, 3)"}) {
      StatusOr<int64_t> v = (*c)->QueryInt(sql);
      if (v.ok()) {
        total += *v;
        break;
      }
      if (v.status().code() != StatusCode::kDataLoss) return v.status();
    }
  }
  return total;
}

}  // namespace visa::storage

// Bank's views of an instance: the chosen audit (items.chosen_of), the re-audit policy applied
// in write transactions (SettleInstance), its reconciliation (SetReauditPolicy) and the reads of
// every view (AuditsOfInstance). The rules are storage/reaudit.h's.
#include <algorithm>

#include "core/view_key.h"
#include "storage/bank.h"
#include "storage/bank_impl.h"
#include "storage/row_codec.h"

namespace visa::storage {

ReauditPolicy Bank::Impl::Policy() const {
  MutexLock l(&policy_mu);
  return policy;
}

namespace {

StatusOr<std::vector<ViewRow>> ReadViewRows(Connection& c, std::string_view instance_key) {
  static const char* kSql =
      "SELECT id, view_rank, state, status, reliability, chosen_of IS NOT NULL FROM items "
      "WHERE audit_key = ?1 UNION ALL "
      "SELECT id, view_rank, state, status, reliability, chosen_of IS NOT NULL FROM items "
      "WHERE instance_key = ?1";
  Stmt q = c.Prepare(kSql);
  q.BindText(1, instance_key);
  std::vector<ViewRow> rows;
  StepResult r;
  while ((r = q.Step()) == StepResult::kRow) {
    ViewRow v;
    v.id = q.Int(0);
    v.rank = static_cast<int>(q.Int(1));
    v.state = static_cast<int>(q.Int(2));
    if (!q.IsNull(3)) {
      v.status = static_cast<AuditStatus>(std::clamp<int64_t>(q.Int(3), 0, 3));
    }
    v.reliability = q.OptDouble(4);
    v.chosen = q.Int(5) != 0;
    rows.push_back(v);
  }
  if (r == StepResult::kError) return q.error("read the views of " + std::string(instance_key));
  return rows;
}

Status SetState(Connection& w, int64_t id, CropState to, CropState from) {
  Stmt u = w.Prepare("UPDATE items SET state = ?2 WHERE id = ?1 AND state = ?3");
  u.BindInt(1, id);
  u.BindInt(2, static_cast<int>(to));
  u.BindInt(3, static_cast<int>(from));
  return u.Run(to == CropState::kHeld ? "hold a view" : "release a view");
}

}  // namespace

Status SettleInstance(Connection& w, std::string_view instance_key, const ReauditPolicy& policy,
                      bool reconcile) {
  StatusOr<std::vector<ViewRow>> rows = ReadViewRows(w, instance_key);
  if (!rows.ok()) return rows.status();
  std::vector<ViewRow>& v = *rows;
  // The chosen audit: clear a stale mark first (chosen_of is UNIQUE), then mark.
  const std::optional<size_t> chosen = ChooseView(v);
  for (size_t i = 0; i < v.size(); ++i) {
    if (v[i].chosen && (!chosen || i != *chosen)) {
      Stmt u = w.Prepare("UPDATE items SET chosen_of = NULL WHERE id = ?1");
      u.BindInt(1, v[i].id);
      VISA_RETURN_IF_ERROR(u.Run("unmark the chosen audit"));
    }
  }
  if (chosen && !v[*chosen].chosen) {
    Stmt u = w.Prepare("UPDATE items SET chosen_of = ?2 WHERE id = ?1");
    u.BindInt(1, v[*chosen].id);
    u.BindText(2, instance_key);
    VISA_RETURN_IF_ERROR(u.Run("mark the chosen audit"));
  }
  if (reconcile) {
    for (size_t i : ViewsToHold(v, policy)) {
      VISA_RETURN_IF_ERROR(SetState(w, v[i].id, CropState::kHeld, CropState::kPending));
      v[i].state = static_cast<int>(CropState::kHeld);
    }
  }
  if (std::optional<size_t> next = ViewToRelease(v, policy)) {
    VISA_RETURN_IF_ERROR(SetState(w, v[*next].id, CropState::kPending, CropState::kHeld));
  }
  return Status::Ok();
}

Status Bank::SetReauditPolicy(const ReauditPolicy& policy) {
  VISA_RETURN_IF_ERROR(
      ValidateReauditPolicy(policy, "reaudit.below_reliability", "reaudit.max_views"));
  VISA_RETURN_IF_ERROR(impl_->CheckWritable());
  {
    MutexLock l(&impl_->policy_mu);
    impl_->policy = policy;
  }
  // Every instance with a view that is held or pending; one transaction per shard.
  for (const auto& sp : impl_->shards) {
    ShardWriter sw(*sp);
    Connection& w = sw.conn();
    WriteTxn txn(w);
    VISA_RETURN_IF_ERROR(txn.status());
    Stmt q = w.Prepare(
        "SELECT DISTINCT instance_key FROM items WHERE view_rank >= 1 AND state IN (0, 4) AND "
        "instance_key IS NOT NULL");
    StatusOr<std::vector<std::string>> instances = q.ColumnTexts("find held views");
    if (!instances.ok()) return instances.status();
    for (const std::string& key : *instances) {
      VISA_RETURN_IF_ERROR(SettleInstance(w, key, policy, /*reconcile=*/true));
    }
    VISA_RETURN_IF_ERROR(txn.Commit());
  }
  return Status::Ok();
}

ReauditPolicy Bank::reaudit_policy() const { return impl_->Policy(); }

StatusOr<std::vector<AuditRecord>> Bank::AuditsOfInstance(std::string_view key,
                                                          size_t* chosen) const {
  if (key.empty()) return Status::InvalidArgument("key: empty");
  const std::string instance(InstanceKeyOfKey(key));
  auto c = impl_->Reader(impl_->ShardIndexOf(instance));
  if (!c.ok()) return c.status();
  static const std::string kSql = internal::SelectRecordSql() +
                                  " WHERE (audit_key = ?1 OR instance_key = ?1) AND status IS NOT "
                                  "NULL ORDER BY view_rank, audit_key";
  Stmt s = (*c)->Prepare(kSql);
  s.BindText(1, instance);
  std::vector<AuditRecord> out;
  StepResult r;
  while ((r = s.Step()) == StepResult::kRow) {
    StatusOr<AuditRecord> rec = internal::ReadRecord(s);
    if (!rec.ok()) return rec.status();
    out.push_back(std::move(rec).value());
  }
  if (r == StepResult::kError) return s.error("read the views of " + instance);
  if (out.empty()) return Status::NotFound("no audit for key '" + instance + "'");
  if (chosen) {
    *chosen = 0;
    Stmt q = (*c)->Prepare("SELECT audit_key FROM items WHERE chosen_of = ?1");
    q.BindText(1, instance);
    StepResult st = q.Step();
    if (st == StepResult::kError) return q.error("find the chosen audit of " + instance);
    if (st == StepResult::kRow) {
      const std::string k = q.Text(0);
      for (size_t i = 0; i < out.size(); ++i) {
        if (out[i].key() == k) *chosen = i;
      }
    }
  }
  return out;
}

}  // namespace visa::storage

// Bank's runs: BeginRun, EndRun, PutRuns (bank.h); every shard holds every run.
#include <random>

#include "core/record_json.h"
#include "storage/bank.h"
#include "storage/bank_impl.h"

namespace visa::storage {

namespace {

std::string NewRunId(int64_t now_ms) {
  std::random_device rd;
  uint64_t r = (uint64_t{rd()} << 32) ^ rd();
  return "run-" + std::to_string(now_ms) + "-" + Hex64(r).substr(0, 8);
}

}  // namespace

// ---- runs

StatusOr<std::string> Bank::BeginRun(const RunInfo& info) {
  VISA_RETURN_IF_ERROR(impl_->CheckWritable());
  RunInfo run = info;
  if (run.started_unix_ms == 0) run.started_unix_ms = impl_->Now();
  if (run.run_id.empty()) run.run_id = NewRunId(run.started_unix_ms);
  StatusOr<std::vector<RunInfo>> existing = Runs();
  if (!existing.ok()) return existing.status();
  for (const RunInfo& r : *existing) {
    if (r.run_id == run.run_id) return Status::AlreadyExists("run '" + run.run_id + "' exists");
  }
  VISA_RETURN_IF_ERROR(PutRuns({run}));
  return run.run_id;
}

Status Bank::EndRun(std::string_view run_id, int64_t enqueued, int64_t committed, int64_t failed) {
  VISA_RETURN_IF_ERROR(impl_->CheckWritable());
  const int64_t now = impl_->Now();
  for (const auto& sp : impl_->shards) {
    ShardWriter sw(*sp);
    Connection& w = sw.conn();
    Stmt u = w.Prepare(
        "UPDATE runs SET ended_ms = ?2, enqueued = ?3, committed = ?4, failed = ?5 "
        "WHERE run_id = ?1");
    u.BindText(1, run_id);
    u.BindInt(2, now);
    u.BindInt(3, enqueued);
    u.BindInt(4, committed);
    u.BindInt(5, failed);
    VISA_RETURN_IF_ERROR(u.Run("end run"));
    if (w.Changes() == 0) return Status::NotFound("no run '" + std::string(run_id) + "'");
  }
  return Status::Ok();
}

Status Bank::PutRuns(const std::vector<RunInfo>& runs) {
  VISA_RETURN_IF_ERROR(impl_->CheckWritable());
  for (const auto& sp : impl_->shards) {
    ShardWriter sw(*sp);
    Connection& w = sw.conn();
    WriteTxn txn(w);
    VISA_RETURN_IF_ERROR(txn.status());
    for (const RunInfo& r : runs) {
      if (r.run_id.empty()) return Status::InvalidArgument("runs: empty run_id");
      Stmt ins = w.Prepare(
          "INSERT OR IGNORE INTO runs(run_id, model, endpoint, prompt_version, started_ms, "
          "ended_ms, enqueued, committed, failed) VALUES(?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9)");
      ins.BindText(1, r.run_id);
      ins.BindText(2, r.model);
      ins.BindText(3, r.endpoint);
      ins.BindText(4, r.prompt_version);
      ins.BindInt(5, r.started_unix_ms);
      if (r.ended_unix_ms)
        ins.BindInt(6, r.ended_unix_ms);
      else
        ins.BindNull(6);
      ins.BindInt(7, r.enqueued);
      ins.BindInt(8, r.committed);
      ins.BindInt(9, r.failed);
      VISA_RETURN_IF_ERROR(ins.Run("add run"));
    }
    VISA_RETURN_IF_ERROR(txn.Commit());
  }
  return Status::Ok();
}

}  // namespace visa::storage

// `visa audit`: the whole generation in one process, no long-lived server, for batch clusters.
// The same bank, queue and worker loop as `visa serve` (audit/audit_worker.h): it enqueues the
// manifest's crops (only those whose key falls in shard i of N with --shard i/N), runs the
// worker until no crop is pending or leased, and exits. Resumable after any interruption:
// Ctrl-C drains (in-flight answers are committed or their leases released); a SIGKILL leaves
// leases that expire; a rerun enqueues nothing twice and audits only what is not done.
// The wiring is audit/audit_pipeline.h's, shared with `visa serve`; the options are
// config/serve_config.h's (no gRPC: this command's library, visa::app_audit, links no server,
// which the configure checks); the manifest is read by extract/manifest.h's rule, as `visa
// submit` reads it: each bad line is reported (file:line) and skipped, and the run then stops
// before the VLM (exit 1); a torn last line is dropped with a warning. Exit 0 when the shard
// is done, 1 on failure, 2 on a usage error or when --bank holds no bank and --bank-shards is
// not given, cli::kExitInterrupted (130) on Ctrl-C.
#ifndef VISA_APP_AUDIT_COMMAND_H_
#define VISA_APP_AUDIT_COMMAND_H_

#include <cstdint>
#include <nlohmann/json.hpp>
#include <string>

#include "app/config_flags.h"
#include "cli/command.h"
#include "config/serve_config.h"
#include "core/status.h"
#include "storage/bank.h"

namespace visa::app {

int RunAudit(const cli::Args& args);

// "3/16" -> {3, 16}; INVALID_ARGUMENT unless 0 <= i < N.
Status ParseShardSpec(const std::string& spec, uint32_t* index, uint32_t* count);

// The flags of `visa audit` beside the configuration's (ConfigFlags).
struct AuditFlags {
  std::string manifest;
  std::string shard = "0/1";
  std::string config_path;
  int64_t max_crops = 0;  // 0 = no budget
  bool retry_failed = false;
  bool json = false;
};

// The configuration a run uses: --config's file, then the flags given over it, checked as the
// command needs it (a bank and an endpoint given, the shared options' checks with each key's
// flag named, a request timeout, the budget). INVALID_ARGUMENT with the message to print (a
// usage error).
StatusOr<config::ServeConfig> AuditConfigOf(const AuditFlags& f, const cli::FlagSet& flags,
                                            const ConfigFlags& options);

// What a run leaves, for its summary.
struct AuditSummary {
  uint32_t shard_index = 0, shard_count = 1;
  int64_t ours = 0;          // crops of the manifest in this shard
  storage::StateCounts now;  // the bank's crops by state at the end
  int64_t committed = 0;     // audits this run committed
  int64_t max_crops = 0;     // the budget (0 = none)
  bool interrupted = false;

  // The budget stopped the run with crops left.
  bool budget_reached() const;
};

// The summary as text for people ("audit: shard 0/1: 3 crops; done 3, ...", then the budget's
// line when it was reached) and as JSON for scripts (--json).
std::string AuditSummaryText(const AuditSummary& s);
nlohmann::json AuditSummaryJson(const AuditSummary& s);

}  // namespace visa::app

#endif  // VISA_APP_AUDIT_COMMAND_H_

// `visa audit`: the whole generation in one process, no long-lived server, for batch clusters.
// The same bank, queue and worker loop as `visa serve` (audit/audit_worker.h): it enqueues the
// manifest's crops (only those whose key falls in shard i of N with --shard i/N), runs the
// worker until no crop is pending or leased, and exits. Resumable after any interruption:
// Ctrl-C drains (in-flight answers are committed or their leases released); a SIGKILL leaves
// leases that expire; a rerun enqueues nothing twice and audits only what is not done.
// The wiring is audit/audit_pipeline.h's, shared with `visa serve`; the manifest is read by
// extract/manifest.h's rule, as `visa submit` reads it: each bad line is reported (file:line)
// and skipped, and the run then stops before the VLM (exit 1); a torn last line is dropped
// with a warning. Exit 0 when the shard is done, 1 on failure, 2 on a usage error or when
// --bank holds no bank and --bank-shards is not given, cli::kExitInterrupted (130) on Ctrl-C.
#ifndef VISA_APP_AUDIT_COMMAND_H_
#define VISA_APP_AUDIT_COMMAND_H_

#include <cstdint>
#include <string>

#include "cli/command.h"
#include "core/status.h"

namespace visa::app {

int RunAudit(const cli::Args& args);

// "3/16" -> {3, 16}; INVALID_ARGUMENT unless 0 <= i < N.
Status ParseShardSpec(const std::string& spec, uint32_t* index, uint32_t* count);

}  // namespace visa::app

#endif  // VISA_APP_AUDIT_COMMAND_H_

#include "app/audit_command.h"

#include <iostream>
#include <sstream>

#include "app/path_kinds.h"
#include "audit/audit_pipeline.h"
#include "audit/log.h"
#include "audit/manifest_enqueuer.h"
#include "cli/errors.h"
#include "cli/flags.h"
#include "cli/interrupt.h"
#include "cli/progress_bar.h"
#include "core/checked_number.h"
#include "core/prompt.h"
#include "extract/manifest.h"
#include "vlm/vlm_client.h"

namespace visa::app {
namespace {

constexpr char kAuditCommand[] = "visa audit";

// Queues the crops of the manifest that fall in our shard: every bad line is reported and
// skipped (the run then stops before the VLM), a torn last line is dropped with a warning.
// Returns how many crops are ours.
StatusOr<int64_t> EnqueueManifest(const std::string& manifest, uint32_t index, uint32_t count,
                                  storage::Bank* bank) {
  // The manifest's lines are reported as `visa submit` reports them (file:line first).
  const auto report = [](std::string_view line) { cli::Fail(kAuditCommand, line); };
  cli::Progress progress("enqueue", 0);
  audit::EnqueueOptions eo;
  eo.shard_index = index;
  eo.shard_count = count;
  audit::ManifestEnqueuer queue(bank, manifest, eo, &progress, report);
  int64_t bad_lines = 0;
  extract::ManifestEnd end;
  Status read = extract::ReadManifest(
      manifest,
      [&](CropRecord crop, int64_t line) -> Status {
        return queue.Add(std::move(crop), line);  // CANCELLED once interrupted
      },
      [&](const Status& bad) {
        ++bad_lines;
        report(bad.message());
        return Status::Ok();
      },
      &end);
  if (read.code() == StatusCode::kNotFound) {
    return Status::NotFound("--manifest: cannot open " + manifest);
  }
  VISA_RETURN_IF_ERROR(read);
  if (!end.torn.empty()) report(end.torn);
  StatusOr<int64_t> ours = queue.Finish();
  progress.Finish();
  if (bad_lines > 0) {
    return Status::DataLoss(std::to_string(bad_lines) +
                            " bad manifest lines (see above): fix or delete them and rerun");
  }
  return ours;
}

// Declares the command's flags into *f and *options.
void DeclareAuditFlags(cli::FlagSet* flags, AuditFlags* f, ConfigFlags* options) {
  flags->String("manifest", &f->manifest, "crop manifest (JSONL; image paths relative to it)",
                true);
  flags->String("shard", &f->shard, "take only the crops whose key falls in shard i of N");
  flags->String("config", &f->config_path,
                "TOML configuration file of `visa serve` (docs/service.md): its bank.*, vlm.*, "
                "workers.* and reaudit.* keys");
  options->Register(flags, ConfigFlags::kAuditKeys);
  flags->Int("max-crops", &f->max_crops,
             "a budget: stop once this run has committed this many audits (0 = all); the rest "
             "stay queued and a rerun continues");
  flags->Bool("retry-failed", &f->retry_failed,
              "queue the bank's failed crops again before this run (e.g. after restoring a "
              "missing crop file)");
  flags->Bool("json", &f->json, "print the summary's figures as JSON for scripts instead of text");
}

// The pipeline of a run: the configuration's bank, VLM client, worker and re-audit policy;
// the fill queues the failed crops again (--retry-failed), then the manifest's crops of the
// shard, counted into *ours.
audit::PipelineOptions AuditPipelineOptionsOf(const config::ServeConfig& cfg, const AuditFlags& f,
                                              uint32_t index, uint32_t count, int64_t* ours) {
  audit::PipelineOptions po;
  po.bank_dir = cfg.bank_dir;
  po.bank_name = "--bank";
  po.bank.durability =
      cfg.synchronous_full ? storage::Durability::kFull : storage::Durability::kNormal;
  po.bank.quick_check = !cfg.skip_quick_check;
  // Only --bank-shards creates a bank; an existing one keeps its shard count (a rerun resumes).
  po.bank.create_shards = static_cast<uint32_t>(cfg.shards);
  po.fill = [&f, index, count, ours](storage::Bank* bank) -> Status {
    if (f.retry_failed) {
      StatusOr<int64_t> again = bank->RetryFailed();
      if (!again.ok()) return again.status();
      if (*again > 0) {
        cli::Warn(kAuditCommand, std::to_string(*again) + " failed crops queued again");
      }
    }
    StatusOr<int64_t> n = EnqueueManifest(f.manifest, index, count, bank);
    if (!n.ok()) return n.status();
    *ours = *n;
    return Status::Ok();
  };
  vlm::VlmClientOptions vo = VlmOptionsOf(cfg);
  vo.log = [](std::string_view line) { cli::Warn(kAuditCommand, line); };
  po.vlm = std::move(vo);
  po.vlm_name = "--vlm-endpoints";
  // The manifest is read first: its errors show without a VLM.
  po.vlm_check = audit::VlmCheck::kAfterFill;
  po.worker.lease = std::chrono::milliseconds(*MillisOfSeconds(cfg.lease_s));
  po.worker.lease_batch = static_cast<int>(cfg.lease_batch);
  po.worker.prompt = AuditPrompt::Get().text;
  po.worker.prompt_version = AuditPrompt::Get().version;
  po.worker.max_crop_pixels = cfg.max_crop_pixels;
  po.reaudit = cfg.reaudit;
  po.worker.max_commits = f.max_crops;
  // The queue holds the crops' records, not their bytes: each file is read again when its crop
  // is sent, and a file that is gone or changed since it was queued fails that crop.
  po.worker.read_image = audit::QueuedCropReader(f.manifest);
  po.run.model = cfg.model;
  for (const std::string& e : cfg.endpoints) {
    po.run.endpoint += (po.run.endpoint.empty() ? "" : ",") + e;
  }
  po.run.prompt_version = AuditPrompt::Get().version;
  po.run_record_required = true;
  return po;
}

// Opens the pipeline; a bank that is not there names the flag that creates one (a usage
// error: *usage is set).
StatusOr<std::unique_ptr<audit::AuditPipeline>> OpenAuditPipeline(audit::PipelineOptions po,
                                                                  bool* usage) {
  const std::string bank_dir = po.bank_dir;
  audit::AuditPipeline::Step step;
  StatusOr<std::unique_ptr<audit::AuditPipeline>> pipeline =
      audit::AuditPipeline::Open(std::move(po), &step);
  *usage = !pipeline.ok() && step == audit::AuditPipeline::Step::kBank &&
           pipeline.status().code() == StatusCode::kNotFound;
  if (*usage) {
    return Status::NotFound("--bank " + bank_dir +
                            ": no audit bank there; pass --bank-shards N to create one");
  }
  return pipeline;
}

}  // namespace

Status ParseShardSpec(const std::string& spec, uint32_t* index, uint32_t* count) {
  size_t slash = spec.find('/');
  auto bad = [&spec] {
    return Status::InvalidArgument("--shard: expected i/N with 0 <= i < N, got '" + spec + "'");
  };
  if (slash == std::string::npos || slash == 0 || slash + 1 >= spec.size()) return bad();
  for (size_t k = 0; k < spec.size(); ++k) {
    if (k != slash && !std::isdigit(static_cast<unsigned char>(spec[k]))) return bad();
  }
  if (slash > 9 || spec.size() - slash - 1 > 9) return bad();
  unsigned long i = std::stoul(spec.substr(0, slash)), n = std::stoul(spec.substr(slash + 1));
  if (n < 1 || i >= n) return bad();
  *index = static_cast<uint32_t>(i);
  *count = static_cast<uint32_t>(n);
  return Status::Ok();
}

StatusOr<config::ServeConfig> AuditConfigOf(const AuditFlags& f, const cli::FlagSet& flags,
                                            const ConfigFlags& options) {
  config::ServeConfig cfg;
  if (!f.config_path.empty()) {
    if (Status s = config::LoadServeConfigFile(f.config_path, &cfg); !s.ok()) {
      return Status::InvalidArgument("--config: " + s.message());
    }
  }
  options.Apply(flags, &cfg);
  if (cfg.bank_dir.empty()) {
    return Status::InvalidArgument("--bank is required (or bank.dir in --config)");
  }
  if (cfg.endpoints.empty()) {
    return Status::InvalidArgument(
        "--vlm-endpoints: no endpoint given (or vlm.endpoints in --config)");
  }
  if (Status s = config::ValidateWorkConfig(cfg); !s.ok()) {
    return Status::InvalidArgument(WithFlagName(s.message()));
  }
  if (f.max_crops < 0) {
    return Status::InvalidArgument("--max-crops must be >= 0 (0 = no budget)");
  }
  return cfg;
}

bool AuditSummary::budget_reached() const {
  return !interrupted && max_crops > 0 && committed >= max_crops && now.pending + now.leased > 0;
}

std::string AuditSummaryText(const AuditSummary& s) {
  std::ostringstream o;
  o << "audit: shard " << s.shard_index << "/" << s.shard_count << ": " << s.ours << " crops; done "
    << s.now.done << ", failed " << s.now.failed << ", pending " << s.now.pending
    << (s.now.leased > 0 ? ", leased " + std::to_string(s.now.leased) : "")
    << (s.now.held > 0 ? ", held " + std::to_string(s.now.held) +
                             " (further views the re-audit policy has not released; "
                             "--reaudit-below sends them)"
                       : "")
    << " (this run committed " << s.committed << ")\n";
  if (s.budget_reached()) {
    o << "audit: budget reached: this run committed " << s.committed << " crops (--max-crops "
      << s.max_crops << "); " << s.now.pending + s.now.leased
      << " remain: rerun the same command to continue\n";
  }
  return o.str();
}

nlohmann::json AuditSummaryJson(const AuditSummary& s) {
  return {{"shard", std::to_string(s.shard_index) + "/" + std::to_string(s.shard_count)},
          {"crops", s.ours},
          {"done", s.now.done},
          {"failed", s.now.failed},
          {"pending", s.now.pending},
          {"leased", s.now.leased},
          {"held", s.now.held},
          {"committed", s.committed},
          {"budget_reached", s.budget_reached()},
          {"interrupted", s.interrupted}};
}

int RunAudit(const cli::Args& args) {
  cli::FlagSet flags(
      kAuditCommand,
      "Audits the crops of a manifest in one process (no server): enqueue, send to the VLM "
      "endpoint(s), canonicalize, commit into the bank; exits when every crop of the shard is "
      "done or failed. Ctrl-C stops safely; rerun to resume. The bank, VLM, workers and "
      "re-audit options are `visa serve`'s, with the same names and TOML keys (in brackets): "
      "--config reads a `visa serve` file (its serving options are left unread) and the flags "
      "given override it.",
      "visa audit --manifest crops/manifest.jsonl --vlm-endpoints http://127.0.0.1:8000/v1 "
      "--vlm-model Qwen/Qwen3-VL-8B-Instruct --bank banks/3 --bank-shards 1 --shard 3/16");
  AuditFlags f;
  ConfigFlags options;
  DeclareAuditFlags(&flags, &f, &options);
  if (int rc = flags.ParseOrExit(args); rc >= 0) return rc;
  StatusOr<config::ServeConfig> cfg = AuditConfigOf(f, flags, options);
  if (!cfg.ok()) return cli::Fail(kAuditCommand, cfg.status(), cli::kExitUsage);
  for (const std::string& why : {WrongKindOfPath("--manifest", f.manifest, PathUse::kCropManifest),
                                 WrongKindOfPath("--bank", cfg->bank_dir, PathUse::kBankToWrite)}) {
    if (!why.empty()) return cli::Fail(kAuditCommand, why);
  }
  if (!cli::ResolveManifestFlag(kAuditCommand, &f.manifest)) return cli::kExitFailure;
  AuditSummary sum;
  sum.max_crops = f.max_crops;
  if (Status s = ParseShardSpec(f.shard, &sum.shard_index, &sum.shard_count); !s.ok()) {
    return cli::Fail(kAuditCommand, s, cli::kExitUsage);
  }
  cli::InstallInterruptHandlers();
  // The worker's lines as text among the command's own, and only what needs a person: a crop
  // that failed, a blocked endpoint (retries and the drain are in the summary).
  audit::SetLogLevel(audit::LogLevel::kWarn);
  audit::SetLogTextPrefix(kAuditCommand);

  bool usage = false;
  StatusOr<std::unique_ptr<audit::AuditPipeline>> pipeline = OpenAuditPipeline(
      AuditPipelineOptionsOf(*cfg, f, sum.shard_index, sum.shard_count, &sum.ours), &usage);
  if (!pipeline.ok()) {
    return cli::Fail(kAuditCommand, pipeline.status(), usage ? cli::kExitUsage : cli::kExitFailure);
  }
  audit::AuditPipeline& p = **pipeline;
  StatusOr<storage::StateCounts> before = p.bank()->CountsByState();
  if (!before.ok()) return cli::Fail(kAuditCommand, before.status());
  if (Status s = p.Start(); !s.ok()) return cli::Fail(kAuditCommand, s);
  cli::Progress progress("audit", before->total(), before->done + before->failed);
  sum.interrupted = p.Wait(&progress, /*until_idle=*/true);
  p.Finish(std::chrono::milliseconds(*MillisOfSeconds(cfg->drain_s)), std::chrono::seconds(5));
  progress.Finish();
  sum.committed = p.counts().committed;
  sum.now = *before;
  if (StatusOr<storage::StateCounts> end = p.bank()->CountsByState(); end.ok()) sum.now = *end;
  std::cout << (f.json ? AuditSummaryJson(sum).dump(2) + "\n" : AuditSummaryText(sum));
  if (sum.interrupted) {
    return cli::Fail(kAuditCommand, "interrupted; rerun the same command to resume",
                     cli::kExitInterrupted);
  }
  return 0;
}

}  // namespace visa::app

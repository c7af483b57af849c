#include "app/audit_command.h"

#include <iostream>
#include <nlohmann/json.hpp>

#include "app/config_flags.h"
#include "app/path_kinds.h"
#include "audit/audit_pipeline.h"
#include "audit/log.h"
#include "audit/manifest_enqueuer.h"
#include "cli/flags.h"
#include "cli/interrupt.h"
#include "cli/progress_bar.h"
#include "core/checked_number.h"
#include "core/prompt.h"
#include "core/view_key.h"
#include "extract/manifest.h"
#include "storage/bank.h"
#include "vlm/vlm_client.h"

namespace visa::app {
namespace {

int AuditFailed(const Status& s) {
  std::cerr << "visa audit: " << s.message() << "\n";
  return 1;
}

// Queues the crops of the manifest that fall in our shard: every bad line is reported and
// skipped (the run then stops before the VLM), a torn last line is dropped with a warning.
// Returns how many crops are ours.
StatusOr<int64_t> EnqueueManifest(const std::string& manifest, uint32_t index, uint32_t count,
                                  storage::Bank* bank) {
  const auto warn = [](std::string_view line) { std::cerr << "visa audit: " << line << "\n"; };
  cli::Progress progress("enqueue", 0);
  audit::EnqueueOptions eo;
  eo.shard_index = index;
  eo.shard_count = count;
  audit::ManifestEnqueuer queue(bank, manifest, eo, &progress, warn);
  int64_t bad_lines = 0;
  extract::ManifestEnd end;
  Status read = extract::ReadManifest(
      manifest,
      [&](CropRecord crop, int64_t line) -> Status {
        return queue.Add(std::move(crop), line);  // CANCELLED once interrupted
      },
      [&](const Status& bad) {
        ++bad_lines;
        warn(bad.message());
        return Status::Ok();
      },
      &end);
  if (read.code() == StatusCode::kNotFound) {
    return Status::NotFound("--manifest: cannot open " + manifest);
  }
  VISA_RETURN_IF_ERROR(read);
  if (!end.torn.empty()) warn(end.torn);
  StatusOr<int64_t> ours = queue.Finish();
  progress.Finish();
  if (bad_lines > 0) {
    return Status::DataLoss(std::to_string(bad_lines) +
                            " bad manifest lines (see above): fix or delete them and rerun");
  }
  return ours;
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

int RunAudit(const cli::Args& args) {
  cli::FlagSet flags(
      "visa audit",
      "Audits the crops of a manifest in one process (no server): enqueue, send to the VLM "
      "endpoint(s), canonicalize, commit into the bank; exits when every crop of the shard is "
      "done or failed. Ctrl-C stops safely; rerun to resume. The bank, VLM, workers and "
      "re-audit options are `visa serve`'s, with the same names and TOML keys (in brackets): "
      "--config reads a `visa serve` file (its serving options are left unread) and the flags "
      "given override it.",
      "visa audit --manifest crops/manifest.jsonl --vlm-endpoints http://127.0.0.1:8000/v1 "
      "--vlm-model Qwen/Qwen3-VL-8B-Instruct --bank banks/3 --bank-shards 1 --shard 3/16");
  std::string manifest, shard = "0/1", config_path;
  int64_t max_crops = 0;
  bool retry_failed = false;
  flags.String("manifest", &manifest, "crop manifest (JSONL; image paths relative to it)", true);
  flags.String("shard", &shard, "take only the crops whose key falls in shard i of N");
  flags.String("config", &config_path,
               "TOML configuration file of `visa serve` (docs/service.md): its bank.*, vlm.*, "
               "workers.* and reaudit.* keys");
  ConfigFlags options;
  options.Register(&flags, ConfigFlags::kAuditKeys);
  flags.Int("max-crops", &max_crops,
            "a budget: stop once this run has committed this many audits (0 = all); the rest "
            "stay queued and a rerun continues");
  flags.Bool("retry-failed", &retry_failed,
             "queue the bank's failed crops again before this run (e.g. after restoring a "
             "missing crop file)");
  bool json = false;
  flags.Bool("json", &json, "print the summary's figures as JSON for scripts instead of text");
  if (int rc = flags.ParseOrExit(args); rc >= 0) return rc;
  const auto usage_error = [](const std::string& message) {
    std::cerr << "visa audit: " << message << "\n";
    return 2;
  };
  server::ServeConfig cfg;
  if (!config_path.empty()) {
    if (Status s = server::LoadServeConfigFile(config_path, &cfg); !s.ok()) {
      return usage_error("--config: " + s.message());
    }
  }
  if (Status s = options.Apply(flags, &cfg); !s.ok()) return usage_error(s.message());
  if (cfg.bank_dir.empty()) {
    return usage_error("--bank is required (or bank.dir in --config)");
  }
  if (cfg.endpoints.empty()) {
    return usage_error("--vlm-endpoints: no endpoint given (or vlm.endpoints in --config)");
  }
  if (cfg.reaudit_max_views != 0 && cfg.reaudit_below < 0) {
    return usage_error(
        "--reaudit-max-views: needs --reaudit-below (the re-audit policy is off without it)");
  }
  if (Status s = server::ValidateWorkConfig(cfg); !s.ok()) {
    return usage_error(WithFlagName(s.message()));
  }
  if (!(cfg.request_timeout_s > 0)) {
    return usage_error("vlm.request_timeout_s (--vlm-request-timeout-s): must be > 0 seconds");
  }
  const server::ReauditSettings reaudit_settings = server::ReauditSettingsOf(cfg);
  storage::ReauditPolicy reaudit;
  reaudit.enabled = reaudit_settings.enabled;
  reaudit.below_reliability = reaudit_settings.below_reliability;
  reaudit.max_views = reaudit_settings.max_views;
  if (max_crops < 0) {
    std::cerr << "visa audit: --max-crops must be >= 0 (0 = no budget)\n";
    return 2;
  }
  for (const std::string& why : {WrongKindOfPath("--manifest", manifest, PathUse::kCropManifest),
                                 WrongKindOfPath("--bank", cfg.bank_dir, PathUse::kBankToWrite)}) {
    if (!why.empty()) {
      std::cerr << "visa audit: " << why << "\n";
      return 1;
    }
  }
  if (!cli::ResolveManifestFlag("visa audit", &manifest)) return 1;
  uint32_t index = 0, count = 1;
  if (Status s = ParseShardSpec(shard, &index, &count); !s.ok()) {
    std::cerr << "visa audit: " << s.message() << "\n";
    return 2;
  }
  cli::InstallInterruptHandlers();
  // The worker's lines as text among the command's own, and only what needs a person: a crop
  // that failed, a blocked endpoint (retries and the drain are in the summary).
  audit::SetLogLevel(audit::LogLevel::kWarn);
  audit::SetLogTextPrefix("visa audit");

  audit::PipelineOptions po;
  po.bank_dir = cfg.bank_dir;
  po.bank_name = "--bank";
  po.bank.durability =
      cfg.synchronous_full ? storage::Durability::kFull : storage::Durability::kNormal;
  po.bank.quick_check = !cfg.skip_quick_check;
  // Only --bank-shards creates a bank; an existing one keeps its shard count (a rerun resumes).
  po.bank.create_shards = static_cast<uint32_t>(cfg.shards);
  int64_t ours = 0;
  po.fill = [&](storage::Bank* bank) -> Status {
    if (retry_failed) {
      StatusOr<int64_t> again = bank->RetryFailed();
      if (!again.ok()) return again.status();
      if (*again > 0) std::cerr << "visa audit: " << *again << " failed crops queued again\n";
    }
    StatusOr<int64_t> n = EnqueueManifest(manifest, index, count, bank);
    if (!n.ok()) return n.status();
    ours = *n;
    return Status::Ok();
  };
  vlm::VlmClientOptions vo = VlmOptionsOf(cfg);
  vo.log = [](std::string_view line) { std::cerr << "visa audit: " << line << "\n"; };
  po.vlm = std::move(vo);
  po.vlm_name = "--vlm-endpoints";
  // The manifest is read first: its errors show without a VLM.
  po.vlm_check = audit::VlmCheck::kAfterFill;
  po.worker.lease = std::chrono::milliseconds(*MillisOfSeconds(cfg.lease_s));
  po.worker.lease_batch = static_cast<int>(cfg.lease_batch);
  po.worker.prompt = AuditPrompt::Get().text;
  po.worker.prompt_version = AuditPrompt::Get().version;
  po.worker.max_crop_pixels = cfg.max_crop_pixels;
  po.reaudit = reaudit;
  po.worker.max_commits = max_crops;
  // The queue holds the crops' records, not their bytes: each file is read again when its crop
  // is sent, and a file that is gone or changed since it was queued fails that crop.
  po.worker.read_image = audit::QueuedCropReader(manifest);
  po.run.model = cfg.model;
  for (const std::string& e : cfg.endpoints) {
    po.run.endpoint += (po.run.endpoint.empty() ? "" : ",") + e;
  }
  po.run.prompt_version = AuditPrompt::Get().version;
  po.run_record_required = true;

  audit::AuditPipeline::Step step;
  StatusOr<std::unique_ptr<audit::AuditPipeline>> pipeline =
      audit::AuditPipeline::Open(std::move(po), &step);
  if (!pipeline.ok() && step == audit::AuditPipeline::Step::kBank &&
      pipeline.status().code() == StatusCode::kNotFound) {
    std::cerr << "visa audit: --bank " << cfg.bank_dir
              << ": no audit bank there; pass --bank-shards N to create one\n";
    return 2;
  }
  if (!pipeline.ok()) return AuditFailed(pipeline.status());
  audit::AuditPipeline& p = **pipeline;

  StatusOr<storage::StateCounts> before = p.bank()->CountsByState();
  if (!before.ok()) return AuditFailed(before.status());
  if (Status s = p.Start(); !s.ok()) return AuditFailed(s);
  cli::Progress progress("audit", before->total(), before->done + before->failed);
  const bool interrupted = p.Wait(&progress, /*until_idle=*/true);
  p.Finish(std::chrono::milliseconds(*MillisOfSeconds(cfg.drain_s)), std::chrono::seconds(5));
  progress.Finish();
  const audit::WorkerCounts wc = p.counts();
  storage::StateCounts now = *before;
  if (StatusOr<storage::StateCounts> end = p.bank()->CountsByState(); end.ok()) now = *end;
  const int64_t remaining = now.pending + now.leased;
  const bool budget_reached =
      !interrupted && max_crops > 0 && wc.committed >= max_crops && remaining > 0;
  if (json) {
    const nlohmann::json j = {{"shard", std::to_string(index) + "/" + std::to_string(count)},
                              {"crops", ours},
                              {"done", now.done},
                              {"failed", now.failed},
                              {"pending", now.pending},
                              {"leased", now.leased},
                              {"held", now.held},
                              {"committed", wc.committed},
                              {"budget_reached", budget_reached},
                              {"interrupted", interrupted}};
    std::cout << j.dump(2) << "\n";
  } else {
    std::cout << "audit: shard " << index << "/" << count << ": " << ours << " crops; done "
              << now.done << ", failed " << now.failed << ", pending " << now.pending
              << (now.leased > 0 ? ", leased " + std::to_string(now.leased) : "")
              << (now.held > 0 ? ", held " + std::to_string(now.held) +
                                     " (further views the re-audit policy has not released; "
                                     "--reaudit-below sends them)"
                               : "")
              << " (this run committed " << wc.committed << ")\n";
  }
  if (!json && budget_reached) {
    std::cout << "audit: budget reached: this run committed " << wc.committed
              << " crops (--max-crops " << max_crops << "); " << remaining
              << " remain: rerun the same command to continue\n";
  }
  if (interrupted) {
    std::cerr << "visa audit: interrupted; rerun the same command to resume\n";
    return cli::kExitInterrupted;
  }
  return 0;
}

}  // namespace visa::app

#include "app/audit_command.h"

#include <iostream>
#include <nlohmann/json.hpp>

#include "app/reaudit_flags.h"
#include "audit/audit_pipeline.h"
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
        VISA_RETURN_IF_ERROR(queue.Add(std::move(crop), line));
        if (cli::InterruptRequested()) return Status::Cancelled("interrupted while enqueueing");
        return Status::Ok();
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
      "done or failed. Ctrl-C stops safely; rerun to resume.",
      "visa audit --manifest crops/manifest.jsonl --vlm http://127.0.0.1:8000/v1 "
      "--model Qwen/Qwen3-VL-8B-Instruct --bank banks/3 --bank-shards 1 --shard 3/16");
  std::string manifest, vlm_urls, model = "Qwen/Qwen3-VL-8B-Instruct", bank_dir, shard = "0/1";
  std::string api_key_env, api_key_file;
  int64_t max_crops = 0, inflight = 64, bank_shards = 0, max_attempts = 5, lease_s = 300,
          max_crop_pixels = 0;
  double timeout_s = 120;
  bool structured = false, full_sync = false, retry_failed = false;
  flags.String("manifest", &manifest, "crop manifest (JSONL; image paths relative to it)", true);
  flags.String("vlm", &vlm_urls, "endpoint base URL(s), comma-separated", true);
  flags.String("model", &model, "the served model");
  flags.String("bank", &bank_dir, "bank directory (created only with --bank-shards)", true);
  flags.String("shard", &shard, "take only the crops whose key falls in shard i of N");
  flags.Int("inflight", &inflight, "requests in flight per endpoint");
  flags.Int("bank-shards", &bank_shards,
            "create the bank with this many shard files when --bank holds none (an existing "
            "bank must have as many; rerunning the same command resumes)");
  flags.String("api-key-env", &api_key_env, "environment variable holding the API key");
  flags.String("api-key-file", &api_key_file, "file holding the API key");
  flags.Int("max-attempts", &max_attempts, "HTTP attempts per request");
  flags.Double("timeout-s", &timeout_s, "total timeout of one attempt");
  flags.Int("lease-s", &lease_s, "a crop leased by a process that died returns after this");
  flags.Bool("structured-output", &structured, "send the answer's JSON schema (response_format)");
  flags.Bool("sync-full", &full_sync, "synchronous=FULL: commits survive power loss");
  flags.Int("max-crop-pixels", &max_crop_pixels,
            "resize a crop with more pixels than this (same aspect ratio) before sending it; the "
            "bank keeps the original (0 = off)");
  double reaudit_below = 0;
  int64_t reaudit_max_views = kMaxViews;
  DeclareReauditFlags(&flags, &reaudit_below, &reaudit_max_views, /*with_config_keys=*/false);
  flags.Int("max-crops", &max_crops,
            "a budget: stop once this run has committed this many audits (0 = all); the rest "
            "stay queued and a rerun continues");
  flags.Bool("retry-failed", &retry_failed,
             "queue the bank's failed crops again before this run (e.g. after restoring a "
             "missing crop file)");
  bool json = false;
  flags.Bool("json", &json, "print the summary's figures as JSON for scripts instead of text");
  if (int rc = flags.ParseOrExit(args); rc >= 0) return rc;
  storage::ReauditPolicy reaudit;
  reaudit.enabled = flags.Given("reaudit-below");
  reaudit.below_reliability = reaudit_below;
  reaudit.max_views = NarrowInt<int>(reaudit_max_views).value_or(0);  // 0: refused below
  if (flags.Given("reaudit-max-views") && !reaudit.enabled) {
    std::cerr << "visa audit: --reaudit-max-views: needs --reaudit-below (the re-audit policy "
                 "is off without it)\n";
    return 2;
  }
  if (Status s = storage::ValidateReauditPolicy(reaudit, "--reaudit-below", "--reaudit-max-views");
      !s.ok()) {
    std::cerr << "visa audit: " << s.message() << "\n";
    return 2;
  }
  if (max_crop_pixels < 0) {
    std::cerr << "visa audit: --max-crop-pixels must be >= 0 (0 = off)\n";
    return 2;
  }
  if (max_crops < 0) {
    std::cerr << "visa audit: --max-crops must be >= 0 (0 = no budget)\n";
    return 2;
  }
  if (!cli::ResolveManifestFlag("visa audit", &manifest)) return 1;
  uint32_t index = 0, count = 1;
  if (Status s = ParseShardSpec(shard, &index, &count); !s.ok()) {
    std::cerr << "visa audit: " << s.message() << "\n";
    return 2;
  }
  if (inflight < 1 || inflight > 4096) {
    std::cerr << "visa audit: --inflight: expected 1..4096\n";
    return 2;
  }
  if (bank_shards < 0 || bank_shards > 1024) {
    std::cerr << "visa audit: --bank-shards: expected 1..1024\n";
    return 2;
  }
  // Bounded so that none wraps into an int or overflows in milliseconds.
  if (max_attempts < 1 || max_attempts > 1000) {
    std::cerr << "visa audit: --max-attempts: expected 1..1000\n";
    return 2;
  }
  if (!(timeout_s > 0) || !MillisOfSeconds(timeout_s)) {
    std::cerr << "visa audit: --timeout-s: expected seconds in (0, 2147483]\n";
    return 2;
  }
  if (lease_s < 1 || lease_s > 2147483) {
    std::cerr << "visa audit: --lease-s: expected seconds in [1, 2147483]\n";
    return 2;
  }
  std::vector<std::string> urls = cli::SplitList(vlm_urls);
  if (urls.empty()) {
    std::cerr << "visa audit: --vlm: no endpoint given\n";
    return 2;
  }
  cli::InstallInterruptHandlers();

  audit::PipelineOptions po;
  po.bank_dir = bank_dir;
  po.bank_name = "--bank";
  po.bank.durability = full_sync ? storage::Durability::kFull : storage::Durability::kNormal;
  // Only --bank-shards creates a bank; an existing one keeps its shard count (a rerun resumes).
  po.bank.create_shards = static_cast<uint32_t>(bank_shards);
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
  vlm::VlmClientOptions vo;
  for (const std::string& u : urls) vo.endpoints.push_back({u, static_cast<int>(inflight)});
  vo.model = model;
  vo.api_key_env = api_key_env;
  vo.api_key_file = api_key_file;
  vo.max_attempts = static_cast<int>(max_attempts);
  vo.request_timeout_ms = static_cast<int>(*MillisOfSeconds(timeout_s));
  if (structured) vo.json_schema = AuditPrompt::Get().JsonSchema().dump();
  vo.log = [](std::string_view line) { std::cerr << "visa audit: " << line << "\n"; };
  po.vlm = std::move(vo);
  po.vlm_name = "--vlm";
  // The manifest is read first: its errors show without a VLM.
  po.vlm_check = audit::VlmCheck::kAfterFill;
  po.worker.lease = std::chrono::seconds(lease_s);
  po.worker.prompt = AuditPrompt::Get().text;
  po.worker.prompt_version = AuditPrompt::Get().version;
  po.worker.max_crop_pixels = max_crop_pixels;
  po.reaudit = reaudit;
  po.worker.max_commits = max_crops;
  // The queue holds the crops' records, not their bytes: each file is read again when its crop
  // is sent, and a file that is gone or changed since it was queued fails that crop.
  po.worker.read_image = audit::QueuedCropReader(manifest);
  po.run.model = model;
  po.run.endpoint = vlm_urls;
  po.run.prompt_version = AuditPrompt::Get().version;
  po.run_record_required = true;

  audit::AuditPipeline::Step step;
  StatusOr<std::unique_ptr<audit::AuditPipeline>> pipeline =
      audit::AuditPipeline::Open(std::move(po), &step);
  if (!pipeline.ok() && step == audit::AuditPipeline::Step::kBank &&
      pipeline.status().code() == StatusCode::kNotFound) {
    std::cerr << "visa audit: --bank " << bank_dir
              << ": no audit bank there; pass --bank-shards N to create one\n";
    return 2;
  }
  if (!pipeline.ok()) return AuditFailed(pipeline.status());
  audit::AuditPipeline& p = **pipeline;

  StatusOr<storage::StateCounts> before = p.bank()->CountsByState();
  if (!before.ok()) return AuditFailed(before.status());
  if (Status s = p.Start(); !s.ok()) return AuditFailed(s);
  cli::Progress progress("audit", before->total(), before->done + before->failed);
  const bool interrupted = p.Wait(cli::InterruptRequested, /*until_idle=*/true, &progress);
  p.Finish(std::chrono::seconds(30), std::chrono::seconds(5));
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

#include "app/audit_command.h"

#include <filesystem>
#include <fstream>
#include <iostream>
#include <thread>

#include "cli/flags.h"
#include "cli/interrupt.h"
#include "cli/progress_bar.h"
#include "core/prompt.h"
#include "core/record_json.h"
#include "core/relative_path.h"
#include "core/shard.h"
#include "fileio/regular_file.h"
#include "server/audit_worker.h"
#include "server/bank_lock.h"
#include "server/limits.h"
#include "storage/bank.h"
#include "vlm/vlm_client.h"

namespace visa::app {
namespace {

namespace fs = std::filesystem;

int AuditFailed(const Status& s) {
  std::cerr << "visa audit: " << s.message() << "\n";
  return 1;
}

// Enqueues the crops of the manifest that fall in our shard, in batches. Returns how many
// crops are ours.
StatusOr<int64_t> EnqueueManifest(const std::string& manifest, uint32_t index, uint32_t count,
                                  storage::Bank* bank) {
  std::ifstream in(manifest);
  if (!in) return Status::NotFound("--manifest: cannot open " + manifest);
  const fs::path dir = fs::path(manifest).parent_path();
  cli::Progress progress("enqueue", 0);
  std::vector<storage::CropToEnqueue> batch;
  int64_t ours = 0, line_no = 0, rejected = 0;
  const server::Limits limits;
  auto flush = [&]() -> Status {
    if (batch.empty()) return Status::Ok();
    StatusOr<std::vector<storage::EnqueueResult>> r = bank->Enqueue(batch, /*replace=*/false);
    if (!r.ok()) return r.status();
    for (size_t i = 0; i < r->size(); ++i) {
      if ((*r)[i].outcome == storage::EnqueueOutcome::kRejected) {
        ++rejected;
        std::cerr << "visa audit: crop " << batch[i].crop.audit_key
                  << " rejected: " << (*r)[i].status.message() << "\n";
      }
    }
    progress.Add(static_cast<int64_t>(batch.size()));
    batch.clear();
    return Status::Ok();
  };
  for (std::string line; std::getline(in, line);) {
    ++line_no;
    if (line.empty()) continue;
    StatusOr<CropRecord> crop = CropRecordFromJsonLine(line);
    if (!crop.ok()) {
      // A torn last line (extraction interrupted mid-write) is not an error; others are.
      if (in.peek() == EOF) break;
      return crop.status().WithContext(manifest + ":" + std::to_string(line_no));
    }
    if (ShardOf(crop->audit_key, count) != index) continue;
    ++ours;
    // image_path comes from the manifest: it must stay under the manifest's directory.
    Status path_ok = CheckRelativePath(crop->image_path, "image_path");
    if (!path_ok.ok()) return path_ok.WithContext(manifest + ":" + std::to_string(line_no));
    // Only a regular file within the image limit is read, and it is checked as `visa serve`
    // checks a submitted one (server/limits.h) before it can reach the VLM.
    StatusOr<std::string> jpeg =
        fileio::ReadRegularFile((dir / crop->image_path).string(), limits.max_image_bytes);
    if (!jpeg.ok()) return jpeg.status().WithContext(manifest + ":" + std::to_string(line_no));
    if (Status img = server::ValidateCropImage(*jpeg, limits, "image"); !img.ok()) {
      ++rejected;
      std::cerr << "visa audit: " << manifest << ":" << line_no << ": crop " << crop->audit_key
                << " rejected: " << img.message() << "\n";
      continue;
    }
    batch.push_back({std::move(crop).value(), std::move(jpeg).value()});
    if (batch.size() >= 256) VISA_RETURN_IF_ERROR(flush());
    if (cli::InterruptRequested()) return Status::Cancelled("interrupted while enqueueing");
  }
  VISA_RETURN_IF_ERROR(flush());
  progress.Finish();
  if (rejected > 0) {
    return Status::InvalidArgument(std::to_string(rejected) +
                                   " crops rejected (see above); nothing else was changed");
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
  int64_t inflight = 64, bank_shards = 0, max_attempts = 5, lease_s = 300, max_crop_pixels = 0;
  double timeout_s = 120;
  bool structured = false, full_sync = false;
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
  if (int rc = flags.ParseOrExit(args); rc >= 0) return rc;
  if (max_crop_pixels < 0) {
    std::cerr << "visa audit: --max-crop-pixels must be >= 0 (0 = off)\n";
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
  std::vector<std::string> urls = cli::SplitList(vlm_urls);
  if (urls.empty()) {
    std::cerr << "visa audit: --vlm: no endpoint given\n";
    return 2;
  }
  cli::InstallInterruptHandlers();

  std::error_code ec;
  const bool existed = fs::exists(bank_dir, ec);
  StatusOr<std::unique_ptr<server::BankLock>> lock =
      server::BankLock::Acquire(bank_dir, bank_shards > 0);
  if (!lock.ok()) return AuditFailed(lock.status().WithContext("--bank " + bank_dir));
  storage::BankOptions bo;
  bo.durability = full_sync ? storage::Durability::kFull : storage::Durability::kNormal;
  // Only --bank-shards creates a bank; an existing one keeps its shard count (a rerun resumes).
  bo.create_shards = static_cast<uint32_t>(bank_shards);
  StatusOr<std::unique_ptr<storage::Bank>> bank = storage::Bank::Open(bank_dir, bo);
  if (!bank.ok() && bank.status().code() == StatusCode::kNotFound) {
    std::cerr << "visa audit: --bank " << bank_dir
              << ": no audit bank there; pass --bank-shards N to create one\n";
    return 2;
  }
  if (!bank.ok()) return AuditFailed(bank.status().WithContext("--bank " + bank_dir));

  // We hold the bank's lock: any lease in it belongs to a process that died.
  if (StatusOr<int64_t> orphans = (*bank)->ReleaseAllLeases(); !orphans.ok()) {
    return AuditFailed(orphans.status());
  }
  // A bank this run created holds only the queue it just filled: when the run cannot go on
  // (bad manifest, unreachable VLM), it is removed rather than left behind looking like a bank
  // to resume.
  auto discard_new_bank = [&] {
    if (existed) return;
    bank->reset();
    lock->reset();
    fs::remove_all(bank_dir, ec);
  };
  StatusOr<int64_t> ours = EnqueueManifest(manifest, index, count, bank->get());
  if (!ours.ok()) {
    discard_new_bank();
    return AuditFailed(ours.status());
  }

  vlm::VlmClientOptions vo;
  for (const std::string& u : urls) vo.endpoints.push_back({u, static_cast<int>(inflight)});
  vo.model = model;
  vo.api_key_env = api_key_env;
  vo.api_key_file = api_key_file;
  vo.max_attempts = static_cast<int>(max_attempts);
  vo.request_timeout_ms = static_cast<int>(timeout_s * 1000);
  if (structured) vo.json_schema = AuditPrompt::Get().JsonSchema().dump();
  vo.log = [](std::string_view line) { std::cerr << "visa audit: " << line << "\n"; };
  StatusOr<std::unique_ptr<vlm::VlmClient>> client = vlm::VlmClient::Create(vo);
  if (!client.ok()) {
    discard_new_bank();
    return AuditFailed(client.status().WithContext("--vlm"));
  }

  storage::RunInfo run;
  run.model = model;
  run.endpoint = vlm_urls;
  run.prompt_version = AuditPrompt::Get().version;
  StatusOr<std::string> run_id = (*bank)->BeginRun(run);
  if (!run_id.ok()) return AuditFailed(run_id.status());

  StatusOr<storage::StateCounts> before = (*bank)->CountsByState();
  if (!before.ok()) return AuditFailed(before.status());
  const int64_t done_before = before->done + before->failed;

  server::WorkerOptions wo;
  wo.lease = std::chrono::seconds(lease_s);
  wo.prompt = AuditPrompt::Get().text;
  wo.prompt_version = AuditPrompt::Get().version;
  wo.max_crop_pixels = max_crop_pixels;
  server::AuditWorker worker(bank->get(), client->get(), wo);
  worker.Start();
  cli::Progress progress("audit", before->total(), done_before);
  bool interrupted = false;
  storage::StateCounts now = *before;
  // The bank is asked every 200 ms (progress), and as soon as this run's worker has finished as
  // many crops as were waiting: the run then ends within 20 ms of its last commit, not 200.
  const int64_t waiting = before->pending + before->leased;
  auto asked = std::chrono::steady_clock::now();
  while (true) {
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
    const server::WorkerCounts wc = worker.counts();
    const auto t = std::chrono::steady_clock::now();
    if (wc.committed + wc.failed < waiting && t - asked < std::chrono::milliseconds(200) &&
        !cli::InterruptRequested()) {
      continue;
    }
    asked = t;
    StatusOr<storage::StateCounts> c = (*bank)->CountsByState();
    if (c.ok()) {
      now = *c;
      progress.SetTotal(now.total());
      progress.Set(now.done + now.failed);
      if (now.pending + now.leased == 0) break;
    }
    if (cli::InterruptRequested()) {
      interrupted = true;
      break;
    }
  }
  worker.Drain(std::chrono::seconds(30));
  (*client)->Shutdown(std::chrono::seconds(5));
  progress.Finish();
  server::WorkerCounts wc = worker.counts();
  (void)(*bank)->EndRun(*run_id, *ours, wc.committed, wc.failed);
  StatusOr<storage::StateCounts> end = (*bank)->CountsByState();
  if (end.ok()) now = *end;
  std::cout << "audit: shard " << index << "/" << count << ": " << *ours << " crops; done "
            << now.done << ", failed " << now.failed << ", pending " << now.pending + now.leased
            << " (this run committed " << wc.committed << ")\n";
  if (interrupted) {
    std::cerr << "visa audit: interrupted; rerun the same command to resume\n";
    return 130;
  }
  return 0;
}

}  // namespace visa::app

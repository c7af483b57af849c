#include "app/serve_command.h"

#include <grpc/support/log.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>

#include "app/config_flags.h"
#include "app/path_kinds.h"
#include "audit/audit_pipeline.h"
#include "audit/log.h"
#include "cli/errors.h"
#include "cli/flags.h"
#include "cli/interrupt.h"
#include "cli/progress_bar.h"
#include "config/serve_config.h"
#include "core/checked_number.h"
#include "core/prompt.h"
#include "server/audit_server.h"
#include "storage/bank.h"
#include "vlm/vlm_client.h"

namespace visa::app {
namespace {

Status LoadTokens(const config::ServeConfig& c, server::TokenTable* t) {
  t->set_allow_unauthenticated(c.allow_unauthenticated);
  if (!c.reader_tokens_file.empty()) {
    VISA_RETURN_IF_ERROR(t->LoadFile(c.reader_tokens_file, server::Role::kReader)
                             .WithContext("auth.reader_tokens_file"));
  }
  if (!c.writer_tokens_file.empty()) {
    VISA_RETURN_IF_ERROR(t->LoadFile(c.writer_tokens_file, server::Role::kWriter)
                             .WithContext("auth.writer_tokens_file"));
  }
  if (!c.admin_tokens_file.empty()) {
    VISA_RETURN_IF_ERROR(t->LoadFile(c.admin_tokens_file, server::Role::kAdmin)
                             .WithContext("auth.admin_tokens_file"));
  }
  return Status::Ok();
}

// The server's VLM client: an endpoint down at start must not keep the queries down (it is
// probed until it answers), and its events go to the log.
vlm::VlmClientOptions ServeVlmOptionsOf(const config::ServeConfig& c) {
  vlm::VlmClientOptions o = VlmOptionsOf(c);
  o.open_unreachable_at_start = true;
  o.log = [](std::string_view line) {
    audit::Log(audit::LogLevel::kWarn, "vlm.event", {{"message", std::string(line)}});
  };
  return o;
}

// gRPC's own log lines ("E1225 ... chttp2_server.cc:1045] UNKNOWN:No address added ...") go
// into the server's log, as warnings (its errors) or debug lines, not raw onto stderr.
void LogGrpcLine(gpr_log_func_args* args) {
  audit::Log(
      args->severity == GPR_LOG_SEVERITY_ERROR ? audit::LogLevel::kWarn : audit::LogLevel::kDebug,
      "grpc.log",
      {{"source", std::string(args->file) + ":" + std::to_string(args->line)},
       {"message", args->message}});
}

// What a start that created a bank and then failed leaves: nothing. A bank directory that was
// not there is removed whole; one that was there empty is emptied again.
struct NewBankGuard {
  std::string dir;
  bool existed_as_bank = false, dir_existed = false, dir_was_empty = false;

  explicit NewBankGuard(std::string d) : dir(std::move(d)) {
    std::error_code ec;
    existed_as_bank = storage::BankExists(dir);
    dir_existed = std::filesystem::exists(dir, ec);
    dir_was_empty = dir_existed && std::filesystem::is_empty(dir, ec);
  }
  void Undo() const {
    if (existed_as_bank) return;
    std::error_code ec;
    if (!dir_existed) {
      std::filesystem::remove_all(dir, ec);
    } else if (dir_was_empty) {
      for (const auto& e : std::filesystem::directory_iterator(dir, ec)) {
        std::filesystem::remove_all(e.path(), ec);
      }
    }
  }
};

// The configuration: the file of --config (if any), then the flags over it; checked, with
// its log level set.
Status ConfigOf(const std::string& config_path, const cli::FlagSet& flags,
                const ConfigFlags& options, config::ServeConfig* cfg) {
  if (!config_path.empty()) {
    Status s = config::LoadServeConfigFile(config_path, cfg);
    if (!s.ok()) return Status(s.code(), "--config: " + s.message());
  }
  options.Apply(flags, cfg);
  VISA_RETURN_IF_ERROR(config::ValidateServeConfig(*cfg));
  std::optional<audit::LogLevel> level = audit::LogLevelFromName(cfg->log_level);
  if (!level) {
    return Status::InvalidArgument("server.log_level: expected debug, info, warn or error");
  }
  audit::SetLogLevel(*level);
  return Status::Ok();
}

// The audit pipeline the configuration asks for.
audit::PipelineOptions ServePipelineOptionsOf(const config::ServeConfig& cfg) {
  audit::PipelineOptions po;
  po.bank_dir = cfg.bank_dir;
  po.bank_name = "bank.dir";
  po.bank.read_only = cfg.read_only;
  // Only a given shard count creates a bank; an existing one must then have as many.
  po.bank.create_shards = cfg.read_only ? 0 : static_cast<uint32_t>(cfg.shards);
  po.bank.expect_shards = cfg.read_only ? static_cast<uint32_t>(cfg.shards) : 0;
  po.bank.quick_check = !cfg.skip_quick_check;
  po.bank.durability =
      cfg.synchronous_full ? storage::Durability::kFull : storage::Durability::kNormal;
  // The VLM endpoints are checked first (GET /models): a wrong URL leaves no bank behind.
  // Without endpoints the server queues and serves, but audits nothing (a read-only replica,
  // or a queue filled before the GPUs are up).
  if (!cfg.endpoints.empty()) po.vlm = ServeVlmOptionsOf(cfg);
  po.vlm_name = "vlm.endpoints";
  po.vlm_check = audit::VlmCheck::kBeforeBank;
  po.worker.lease = std::chrono::milliseconds(static_cast<int64_t>(cfg.lease_s * 1000));
  po.worker.lease_batch = static_cast<int>(cfg.lease_batch);
  po.worker.prompt = AuditPrompt::Get().text;
  po.worker.prompt_version = AuditPrompt::Get().version;
  po.worker.start_paused = cfg.start_paused;
  po.worker.max_crop_pixels = cfg.max_crop_pixels;
  po.reaudit = cfg.reaudit;
  // The run is recorded in the bank so `visa stats` can report the generation cost; a bank
  // that refuses the record (a full disk) is still served.
  po.run.model = cfg.model;
  for (const std::string& e : cfg.endpoints)
    po.run.endpoint += (po.run.endpoint.empty() ? "" : ",") + e;
  po.run.prompt_version = AuditPrompt::Get().version;
  po.run_record_required = false;
  return po;
}

// The bank.open log line: what was opened, and its crops by state.
void LogBankOpen(const config::ServeConfig& cfg, audit::AuditPipeline& p) {
  storage::Bank* bank = p.bank();
  StatusOr<storage::StateCounts> counts = bank->CountsByState();
  if (counts.ok()) {
    audit::Log(audit::LogLevel::kInfo, "bank.open",
               {{"dir", cfg.bank_dir},
                {"shards", std::to_string(bank->shard_count())},
                {"bank_id", bank->bank_id()},
                {"read_only", cfg.read_only ? "true" : "false"},
                {"quick_check", cfg.skip_quick_check ? "skipped" : "ok"},
                {"open_ms", std::to_string(p.open_ms())},
                {"pending", std::to_string(counts->pending)},
                {"done", std::to_string(counts->done)},
                {"failed", std::to_string(counts->failed)},
                {"held", std::to_string(counts->held)},
                {"orphan_leases_released", std::to_string(p.orphan_leases_released())}});
  }
}

// Writes the bound port to `port_file` (if given) atomically, for scripts that wait on it.
void WritePortFile(const std::string& port_file, int port) {
  if (port_file.empty()) return;
  std::string tmp = port_file + ".tmp";
  std::ofstream(tmp) << port << "\n";
  std::rename(tmp.c_str(), port_file.c_str());
}

// Opens the bank and the VLM endpoints of `cfg`; a bank that is not there names the flag that
// creates one.
StatusOr<std::unique_ptr<audit::AuditPipeline>> OpenServePipeline(const config::ServeConfig& cfg) {
  audit::AuditPipeline::Step step;
  StatusOr<std::unique_ptr<audit::AuditPipeline>> pipeline =
      audit::AuditPipeline::Open(ServePipelineOptionsOf(cfg), &step);
  if (!pipeline.ok() && step == audit::AuditPipeline::Step::kBank &&
      pipeline.status().code() == StatusCode::kNotFound) {
    return Status::NotFound("bank.dir " + cfg.bank_dir +
                            ": no audit bank there; give bank.shards (--bank-shards N) to "
                            "create one");
  }
  return pipeline;
}

// The serve.listening log line.
void LogListening(const config::ServeConfig& cfg, const server::AuditServer& server, bool workers) {
  audit::Log(audit::LogLevel::kInfo, "serve.listening",
             {{"listen", cfg.listen},
              {"port", std::to_string(server.port())},
              {"tls", server.tls() ? "on" : "off"},
              {"mtls", cfg.tls_client_ca.empty() ? "off" : "on"},
              {"reflection", cfg.reflection ? "on" : "off"},
              {"workers", workers ? "on" : "off"}});
}

// Starts the pipeline's workers and logs worker.started.
void StartWorkers(const config::ServeConfig& cfg, audit::AuditPipeline& p) {
  const storage::ReauditPolicy& reaudit = cfg.reaudit;
  (void)p.Start();  // an unrecorded run still audits (run_record_required is false)
  audit::Log(audit::LogLevel::kInfo, "worker.started",
             {{"endpoints", std::to_string(cfg.endpoints.size())},
              {"max_in_flight", std::to_string(cfg.max_in_flight)},
              {"prompt_version", AuditPrompt::Get().version},
              {"paused", cfg.start_paused ? "true" : "false"},
              {"reaudit_below",
               reaudit.enabled ? ShortNumber(reaudit.below_reliability) : std::string("off")}});
}

}  // namespace

int RunServe(const cli::Args& args) {
  cli::FlagSet flags(
      "visa serve",
      "Runs the audit server: queues submitted crops in the bank, audits them with the VLM "
      "endpoints, and serves the audits over gRPC. Every option can be set in a TOML file "
      "(--config; the key is shown in brackets) and overridden by its flag. SIGTERM drains.",
      "visa serve --config visa.toml --bank bank/ --vlm-endpoints http://127.0.0.1:8000/v1");
  std::string config_path;
  flags.String("config", &config_path, "TOML configuration file (docs/service.md)");
  ConfigFlags options;
  options.Register(&flags, ConfigFlags::kAllKeys);
  if (int rc = flags.ParseOrExit(args); rc >= 0) return rc;

  config::ServeConfig cfg;
  if (Status s = ConfigOf(config_path, flags, options, &cfg); !s.ok()) {
    return cli::Fail("visa serve", s, cli::kExitUsage);
  }
  gpr_set_log_function(LogGrpcLine);

  if (std::string why = WrongKindOfPath("--bank", cfg.bank_dir,
                                        cfg.read_only ? PathUse::kBank : PathUse::kBankToWrite);
      !why.empty()) {
    return cli::Fail("visa serve", why, cli::kExitUsage);
  }
  server::TokenTable tokens;
  if (Status s = LoadTokens(cfg, &tokens); !s.ok()) return cli::Fail("visa serve", s);
  if (tokens.allow_unauthenticated()) {
    audit::Log(audit::LogLevel::kWarn, "serve.unauthenticated",
               {{"note", "every caller is admin"}});
  }

  // A busy port is refused before the bank is opened (or created).
  if (Status listen = server::CheckListenAddress(cfg.listen); !listen.ok())
    return cli::Fail("visa serve", listen);
  const NewBankGuard new_bank(cfg.bank_dir);
  StatusOr<std::unique_ptr<audit::AuditPipeline>> pipeline = OpenServePipeline(cfg);
  if (!pipeline.ok()) return cli::Fail("visa serve", pipeline.status());
  audit::AuditPipeline& p = **pipeline;
  storage::Bank* bank = p.bank();
  LogBankOpen(cfg, p);
  audit::WorkControl* work = p.work();

  // Listen before the workers lease anything: a server that cannot bind its address (a port in
  // use) stops here without having sent a crop.
  cli::InstallInterruptHandlers();
  StatusOr<std::unique_ptr<server::AuditServer>> server =
      server::AuditServer::Start(cfg, bank, &tokens, work);
  if (!server.ok()) {  // the port was taken since the check: leave no new bank behind
    pipeline->reset();
    new_bank.Undo();
    return cli::Fail("visa serve", server.status());
  }
  LogListening(cfg, **server, work != nullptr);
  if (work) StartWorkers(cfg, p);
  WritePortFile(cfg.port_file, (*server)->port());

  cli::Progress interrupt(cli::Progress::kQuiet);  // the stop request alone, no display
  p.Wait(&interrupt, /*until_idle=*/false);
  audit::Log(audit::LogLevel::kInfo, "serve.draining", {{"drain_s", ShortNumber(cfg.drain_s)}});
  (*server)->SetDraining();
  // In-flight requests the drain leaves are cancelled when the pipeline goes, after the server.
  p.Finish(std::chrono::milliseconds(static_cast<int64_t>(cfg.drain_s * 1000)),
           /*vlm_grace=*/std::chrono::milliseconds(0));
  (*server)->Shutdown(std::chrono::seconds(2));
  // The service's threads (image checks, the progress board) wake the workers and read the
  // bank: they end with the server, before the pipeline that owns both goes.
  server->reset();
  pipeline->reset();
  audit::Log(audit::LogLevel::kInfo, "serve.stopped");
  return 0;
}

}  // namespace visa::app

#include "app/bank_commands.h"

#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <nlohmann/json.hpp>

#include "app/path_kinds.h"
#include "cli/errors.h"
#include "cli/flags.h"
#include "cli/interrupt.h"
#include "cli/progress_bar.h"
#include "core/record_json.h"
#include "core/suggest.h"
#include "storage/bank.h"
#include "storage/bank_check.h"
#include "storage/bank_jsonl.h"
#include "storage/bank_merge.h"

namespace visa::app {
namespace {

// Parses the filter flags shared by export; returns "" or the usage error.
std::string ParseFilter(const std::string& status, const std::string& cls, storage::ListFilter* f) {
  if (!status.empty()) {
    f->status = AuditStatusFromName(status);
    if (!f->status)
      return "--status: '" + status + "' is not one of valid, repaired, invalid, failed";
  }
  if (!cls.empty()) {
    f->audited_class = ObjectClassFromName(cls);
    if (!f->audited_class) return "--class: " + UnknownClassMessage(cls);
  }
  return "";
}

StatusOr<int64_t> CountLines(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return Status::NotFound("cannot open " + path);
  int64_t n = 0;
  char buf[1 << 16];
  while (in.read(buf, sizeof buf) || in.gcount() > 0) {
    n += std::count(buf, buf + in.gcount(), '\n');
  }
  return n;
}

// Merge's report on stderr: each input's figures and what it left out, then the output's.
void PrintMergeReport(const storage::MergeReport& report, const std::string& out_dir,
                      storage::Bank& out) {
  for (const storage::MergeSourceReport& s : report.sources) {
    std::cerr << "  " << s.dir << " (" << s.shards << " shards): " << s.read << " read, "
              << s.inserted << " new, " << s.replaced << " won a conflict, " << s.kept_existing
              << " lost a conflict, " << s.runs << " runs\n";
    for (const std::string& skipped : s.skipped_shards) {
      std::cerr << "  " << s.dir << ": left out: " << skipped << "\n";
    }
    for (const std::string& unverified : s.unverified_shards) {
      std::cerr << "  " << s.dir << ": read unchecked: " << unverified << "\n";
    }
    for (const std::string& lost : s.left_out_records) {
      std::cerr << "  " << s.dir << ": left out: " << lost << "\n";
    }
    for (const std::string& lost : s.lost_rows) {
      std::cerr << "  " << s.dir << ": lost: " << lost << "\n";
    }
  }
  int64_t lost = 0;
  for (const storage::MergeSourceReport& s : report.sources) lost += s.lost_audits;
  auto n = out.CountAudits();
  std::string holds = out_dir + " (" + std::to_string(out.shard_count()) + " shards) holds " +
                      std::to_string(n.ok() ? *n : -1) + " audits";
  if (lost > 0)
    holds += "; " + std::to_string(lost) + " audits of the inputs could not be read (above)";
  cli::Note("visa merge", holds);
}

}  // namespace

int RunExport(const cli::Args& args) {
  cli::FlagSet flags("visa export",
                     "Writes the audits of a bank as JSONL (one AuditRecord per line, key order).",
                     "visa export --bank bank/ --out audits.jsonl --status valid");
  std::string bank_dir, out_path, scene, sample, status, cls;
  flags.String("bank", &bank_dir, "bank directory", /*required=*/true);
  flags.String("out", &out_path, "output file ('-' for stdout)", /*required=*/true);
  flags.String("scene", &scene, "only this scene token");
  flags.String("sample", &sample, "only this sample token");
  flags.String("status", &status, "only this status: valid, repaired, invalid or failed");
  flags.String("class", &cls, "only audits whose audited class is this one");
  bool all_views = false;
  flags.Bool("all-views", &all_views,
             "every view's audit (audit-key order), not one per instance (its chosen audit, "
             "what trainers read)");
  if (int rc = flags.ParseOrExit(args); rc >= 0) return rc;
  storage::ExportOptions o;
  o.filter.all_views = all_views;
  o.filter.scene_token = scene;
  o.filter.sample_token = sample;
  if (std::string e = ParseFilter(status, cls, &o.filter); !e.empty())
    return cli::FailUsage("visa export", e);

  for (const std::string& why :
       {WrongKindOfPath("--bank", bank_dir, PathUse::kBank),
        out_path == "-" ? "" : WrongKindOfPath("--out", out_path, PathUse::kFileToWrite)}) {
    if (!why.empty()) return cli::Fail("visa export", why);
  }
  storage::BankOptions bo;
  bo.read_only = true;
  auto bank = storage::Bank::Open(bank_dir, bo);
  if (!bank.ok())
    return cli::Fail("visa export", "--bank " + bank_dir + ": " + bank.status().message());
  const bool filtered =
      !scene.empty() || !sample.empty() || o.filter.status || o.filter.audited_class;
  int64_t total = 0;
  if (!filtered) {
    auto n = (*bank)->CountAudits();
    if (!n.ok()) return cli::Fail("visa export", n.status().ToString());
    total = *n;
  }
  cli::InstallInterruptHandlers();
  const bool to_stdout = out_path == "-";
  const std::string tmp = out_path + ".tmp-" + std::to_string(getpid());
  std::ofstream file;
  if (!to_stdout) {
    const std::filesystem::path dir = std::filesystem::path(out_path).parent_path();
    std::error_code ec;
    if (!dir.empty() && !std::filesystem::is_directory(dir, ec)) {
      return cli::Fail("visa export", "--out " + out_path + ": the directory " + dir.string() +
                                          " does not exist (create it first, e.g. mkdir -p " +
                                          dir.string() + ")");
    }
    file.open(tmp, std::ios::binary | std::ios::trunc);
    if (!file) return cli::Fail("visa export", "--out " + out_path + ": cannot create " + tmp);
  }
  std::ostream& out = to_stdout ? std::cout : file;
  StatusOr<int64_t> n = Status::Internal("not run");
  {
    cli::Progress progress("export", total);
    o.job = &progress;
    n = storage::ExportJsonl(**bank, out, o);
  }
  if (!to_stdout) file.close();
  if (!n.ok()) {
    if (!to_stdout) std::filesystem::remove(tmp);
    if (n.status().code() == StatusCode::kCancelled)
      return cli::Fail("visa export", "interrupted; no file written", cli::kExitInterrupted);
    return cli::Fail("visa export", n.status().ToString());
  }
  if (!to_stdout) {
    std::error_code ec;
    std::filesystem::rename(tmp, out_path, ec);
    if (ec) return cli::Fail("visa export", "--out " + out_path + ": " + ec.message());
  }
  cli::Note("visa export",
            std::to_string(*n) + " audits written to " + (to_stdout ? "stdout" : out_path));
  return 0;
}

int RunImport(const cli::Args& args) {
  cli::FlagSet flags("visa import",
                     "Adds the audits of a JSONL export to a bank (created with --bank-shards "
                     "if absent). A key already in the bank keeps the better audit: valid over "
                     "invalid, then the newer. Rerunning is safe.",
                     "visa import --bank bank/ --in audits.jsonl --bank-shards 16");
  std::string bank_dir, in_path;
  int64_t shards = 0, batch = 2000;
  flags.String("bank", &bank_dir, "bank directory", /*required=*/true);
  flags.String("in", &in_path, "JSONL file of audit records", /*required=*/true);
  flags.Int("bank-shards", &shards,
            "shard count when creating the bank (must match when it exists)");
  flags.Int("batch", &batch, "records per transaction");
  bool replace_images = false;
  flags.Bool("replace-images", &replace_images,
             "take a record whose key the bank holds with another image (its crop and audit "
             "replace the stored ones when they win); without it such a record is refused");
  if (int rc = flags.ParseOrExit(args); rc >= 0) return rc;
  if (shards < 0 || shards > 4096)
    return cli::FailUsage("visa import", "--bank-shards: must be in [1, 4096]");
  if (batch < 1 || batch > 1000000)
    return cli::FailUsage("visa import", "--batch: must be in [1, 1000000]");
  if (!storage::BankExists(bank_dir) && shards == 0) {
    return cli::FailUsage("visa import", "--bank " + bank_dir +
                                             ": no bank there; pass --bank-shards N to create one");
  }
  for (const std::string& why : {WrongKindOfPath("--in", in_path, PathUse::kAuditExport),
                                 WrongKindOfPath("--bank", bank_dir, PathUse::kBankToWrite)}) {
    if (!why.empty()) return cli::Fail("visa import", why);
  }
  auto lines = CountLines(in_path);
  if (!lines.ok())
    return cli::Fail("visa import", "--in " + in_path + ": " + lines.status().message());
  std::ifstream in(in_path, std::ios::binary);
  if (!in) return cli::Fail("visa import", "--in " + in_path + ": cannot open");
  storage::BankOptions bo;
  bo.create_shards = static_cast<uint32_t>(shards);
  auto bank = storage::Bank::Open(bank_dir, bo);
  if (!bank.ok())
    return cli::Fail("visa import", "--bank " + bank_dir + ": " + bank.status().message());
  cli::InstallInterruptHandlers();
  storage::ImportOptions o;
  o.source = in_path;
  o.batch_size = static_cast<int>(batch);
  o.replace_images = replace_images;
  StatusOr<storage::ImportReport> r = Status::Internal("not run");
  {
    cli::Progress progress("import", *lines);
    o.job = &progress;
    r = storage::ImportJsonl(**bank, in, o);
  }
  if (!r.ok()) return cli::FailRun("visa import", r.status());
  cli::Note("visa import",
            std::to_string(r->lines) + " records: " + std::to_string(r->put.inserted) + " new, " +
                std::to_string(r->put.replaced) + " replaced an older or invalid audit, " +
                std::to_string(r->put.kept_existing) + " kept the bank's better audit");
  return 0;
}

int RunMerge(const cli::Args& args) {
  cli::FlagSet flags(
      "visa merge",
      "Merges audit banks (any shard counts) into one bank of --bank-shards shards. A "
      "key present twice keeps valid over invalid, then the newer. Rerunning is "
      "safe.",
      "visa merge --out merged/ --bank-shards 16 run-0/ run-1/");
  std::string out_dir;
  int64_t shards = 0, batch = 2000;
  std::vector<std::string> inputs;
  flags.String("out", &out_dir, "output bank directory (created when absent)", /*required=*/true);
  flags.Int("bank-shards", &shards, "shard count of the output (required to create it)");
  flags.Int("batch", &batch, "records per transaction");
  bool salvage = false;
  flags.Bool("salvage", &salvage,
             "leave out an input's missing, empty, foreign or corrupt shards (and say which) "
             "instead of stopping, and read around damaged pages row by row (naming the "
             "audits lost): saves the rest of a bank that lost a shard or a page");
  flags.Positional("BANK", &inputs, "input bank directories");
  if (int rc = flags.ParseOrExit(args); rc >= 0) return rc;
  if (inputs.empty()) return cli::FailUsage("visa merge", "no input banks given");
  if (shards < 0 || shards > 4096)
    return cli::FailUsage("visa merge", "--bank-shards: must be in [1, 4096]");
  if (batch < 1 || batch > 1000000)
    return cli::FailUsage("visa merge", "--batch: must be in [1, 1000000]");
  if (!storage::BankExists(out_dir) && shards == 0) {
    return cli::FailUsage("visa merge",
                          "--bank-shards: required to create the output bank " + out_dir);
  }
  for (const std::string& in : inputs) {
    if (std::string why = WrongKindOfPath("input bank", in, PathUse::kBank); !why.empty()) {
      return cli::Fail("visa merge", why);
    }
  }
  if (std::string why = WrongKindOfPath("--out", out_dir, PathUse::kBankToWrite); !why.empty()) {
    return cli::Fail("visa merge", why);
  }
  auto total = storage::CountAuditsIn(inputs, salvage);
  if (!total.ok()) return cli::Fail("visa merge", total.status().message());
  storage::BankOptions bo;
  bo.create_shards = static_cast<uint32_t>(shards);
  auto out = storage::Bank::Open(out_dir, bo);
  if (!out.ok()) return cli::Fail("visa merge", "--out " + out_dir + ": " + out.status().message());
  cli::InstallInterruptHandlers();
  storage::MergeOptions o;
  o.batch_size = static_cast<int>(batch);
  o.salvage = salvage;
  StatusOr<storage::MergeReport> r = Status::Internal("not run");
  {
    cli::Progress progress("merge", *total);
    o.job = &progress;
    r = storage::MergeBanks(inputs, **out, o);
  }
  if (!r.ok()) return cli::FailRun("visa merge", r.status());
  PrintMergeReport(*r, out_dir, **out);
  return 0;
}

namespace {

// Records named one by one by `visa check`; the rest are counted.
constexpr int64_t kMaxRecordProblemsShown = 20;

// `visa check`'s report: JSON on stdout when asked, the problems and the verdict on stderr.
// Returns the exit status (1 when the bank is not sound).
int PrintCheckReport(const std::string& bank_dir, const std::string& bank_id,
                     const storage::BankCheckReport& r, bool json) {
  if (json) {
    const nlohmann::json j = {{"bank", bank_dir},
                              {"shards", r.shards},
                              {"sound", r.sound()},
                              {"records", r.records},
                              {"unsound_records", r.bad_records},
                              {"lost_records", r.lost},
                              {"problems", r.problems},
                              {"bank_id", bank_id},
                              {"manifest", r.manifest}};
    std::cout << j.dump(2) << "\n";
  }
  if (!r.manifest) {
    cli::Warn("visa check", "no " + r.manifest_path +
                                " (a bank made before manifests); the next writable open writes "
                                "it, e.g. `visa import --bank " +
                                bank_dir + " --in /dev/null`");
  }
  if (!r.sound()) {
    for (const std::string& p : r.problems) cli::Error("visa check", p);
    if (r.bad_records > kMaxRecordProblemsShown) {
      cli::Error(
          "visa check",
          "... and " + std::to_string(r.bad_records - kMaxRecordProblemsShown) + " more records");
    }
    std::string unsound = bank_dir + ": " + std::to_string(r.bad_shards) + " of " +
                          std::to_string(r.shards) + " shards are not sound, " +
                          std::to_string(r.bad_records) + " of " +
                          std::to_string(r.records + r.bad_records) + " records are not";
    if (r.lost > 0) unsound += ", " + std::to_string(r.lost) + " more on pages SQLite refuses";
    if (r.bad_records > 0 || r.lost > 0) {
      unsound += " (`visa merge --salvage --out NEW --bank-shards " + std::to_string(r.shards) +
                 " " + bank_dir + "` copies the rest)";
    }
    return cli::Fail("visa check", unsound);
  }
  cli::Note("visa check", bank_dir + ": all " + std::to_string(r.shards) + " shards sound, all " +
                              std::to_string(r.records) + " records read back (bank id " +
                              (bank_id.empty() ? "not recorded yet" : bank_id) + ")");
  return 0;
}

}  // namespace

int RunCheck(const cli::Args& args) {
  cli::FlagSet flags("visa check",
                     "Checks every shard file of a bank: that it is there, is a shard of this "
                     "bank (shard index and count, bank id and shard id against the bank's "
                     "manifest), and passes SQLite's "
                     "integrity_check (every page and index read; about a second per GB); then "
                     "decodes every audit record and checks it against the bank's limits. Never "
                     "writes. Exit 0 when every shard and record is sound, 1 when one is not "
                     "(each is named, with the way to recover), 2 on a usage error.",
                     "visa check --bank bank/");
  std::string bank_dir;
  bool quick = false;
  flags.String("bank", &bank_dir, "bank directory", /*required=*/true);
  flags.Bool("quick", &quick, "quick_check instead (skips matching indexes to the tables)");
  bool json = false;
  flags.Bool("json", &json,
             "also print the result as JSON on stdout for scripts (bank, shards, sound, "
             "records, unsound_records, lost_records, problems, bank_id, manifest)");
  if (int rc = flags.ParseOrExit(args); rc >= 0) return rc;
  if (std::string why = WrongKindOfPath("--bank", bank_dir, PathUse::kBank); !why.empty()) {
    return cli::Fail("visa check", why);
  }
  storage::BankOptions bo;
  bo.read_only = true;
  bo.salvage = true;  // open what can be opened, to check every shard and name every bad one
  auto bank = storage::Bank::Open(bank_dir, bo);
  if (!bank.ok())
    return cli::Fail("visa check", "--bank " + bank_dir + ": " + bank.status().message());
  cli::InstallInterruptHandlers();
  storage::BankCheckOptions co;
  co.quick = quick;
  co.max_record_problems = kMaxRecordProblemsShown;
  StatusOr<storage::BankCheckReport> checked = [&] {
    cli::Progress progress("check", (*bank)->shard_count());
    co.job = &progress;
    return storage::CheckBank(**bank, co);
  }();
  if (!checked.ok()) return cli::FailRun("visa check", checked.status());
  return PrintCheckReport(bank_dir, (*bank)->bank_id(), *checked, json);
}

}  // namespace visa::app

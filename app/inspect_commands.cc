#include "app/inspect_commands.h"

#include <filesystem>
#include <iostream>
#include <sstream>

#include "app/connection_flags.h"
#include "app/path_kinds.h"
#include "cli/errors.h"
#include "cli/flags.h"
#include "client/audit_client.h"
#include "core/record_json.h"
#include "core/suggest.h"
#include "proto_convert/stats_convert.h"
#include "report/crop_files.h"
#include "report/gallery.h"
#include "report/stats_report.h"
#include "storage/bank.h"

namespace visa::app {
namespace {

StatusOr<std::unique_ptr<storage::Bank>> OpenReadOnly(const std::string& dir) {
  storage::BankOptions o;
  o.read_only = true;
  StatusOr<std::unique_ptr<storage::Bank>> bank = storage::Bank::Open(dir, o);
  if (!bank.ok()) {
    if (const std::string why = WrongKindOfPath("--bank", dir, PathUse::kBank); !why.empty()) {
      return Status(bank.status().code(), why);
    }
    return bank.status().WithContext("--bank " + dir);
  }
  return bank;
}

std::string Opt(const std::optional<double>& v) {
  if (!v) return "unknown";
  std::ostringstream o;
  o << *v;
  return o.str();
}

std::string Readable(const AuditRecord& r) {
  std::ostringstream o;
  const CanonicalAudit& a = r.audit;
  o << "audit_key        " << r.key() << "\n"
    << "status           " << AuditStatusName(r.status)
    << (r.error.empty() ? "" : " (" + r.error + ")") << "\n"
    << "scene / sample   " << r.crop.scene_token << " / " << r.crop.sample_token << " (frame "
    << r.crop.frame_index << ", box " << r.crop.box_index << ")\n"
    << "camera           " << r.crop.camera << "\n"
    << "annotation class "
    << (r.crop.annotation_class ? ObjectClassName(*r.crop.annotation_class) : "unknown") << " ("
    << r.crop.category_name << ")\n"
    << "teacher class    " << (a.cls ? ObjectClassName(*a.cls) : "invalid") << "\n"
    << "confidence       " << Opt(a.confidence) << "\n"
    << "confusions       ";
  if (!a.confusions) {
    o << "invalid";
  } else if (a.confusions->empty()) {
    o << "none";
  } else {
    for (const Confusion& c : *a.confusions)
      o << ObjectClassName(c.cls) << " " << c.confidence << "  ";
  }
  o << "\nattributes       ";
  if (!a.attributes) {
    o << "invalid";
  } else {
    bool any = false;
    for (int i = 0; i < kNumAttributes; ++i) {
      if ((*a.attributes)[i]) {
        o << AttributeKey(AttributeAt(i)) << " ";
        any = true;
      }
    }
    if (!any) o << "none";
  }
  o << "\nvisibility       " << (a.visibility ? VisibilityName(*a.visibility) : "unknown") << "\n"
    << "reliability      " << Opt(a.reliability) << "\n"
    << "motion           " << Opt(a.motion_likelihood) << "\n"
    << "subtype          " << a.subtype.value_or("unknown") << "\n"
    << "reason           " << a.reason.value_or("unknown") << "\n";
  if (!r.repairs.empty()) {
    o << "repairs\n";
    for (const std::string& s : r.repairs) o << "  - " << s << "\n";
  }
  o << "model            " << r.model << " (prompt " << r.prompt_version << ")\n"
    << "endpoint         " << r.endpoint << ", " << r.attempts << " attempt(s), " << r.latency_ms
    << " ms, tokens " << r.prompt_tokens << "+" << r.completion_tokens << "\n"
    << "raw response     " << r.raw_response << "\n";
  return o.str();
}

// The --class, --status and --max filters into `o`; what is wrong with one ("" when none).
std::string GalleryFiltersOf(const std::string& cls, const std::string& status, int64_t max_crops,
                             report::GalleryOptions* o) {
  o->max_crops = static_cast<int>(std::min<int64_t>(max_crops, 100000));
  if (!cls.empty()) {
    o->cls = ObjectClassFromName(cls);
    if (!o->cls) return "--class: " + UnknownClassMessage(cls);
  }
  if (!status.empty()) {
    o->status = AuditStatusFromName(status);
    if (!o->status) return "--status: expected valid, repaired, invalid or failed";
  }
  if (max_crops < 0) return "--max: must be >= 0";
  return "";
}

// The error of a page whose `shown` crops all lack their image under `crops_dir`.
std::string NoImagesMessage(int64_t shown, const std::string& crops_dir,
                            const std::string& first_missing) {
  return "none of the " + std::to_string(shown) + " crops shown has an image under --crops " +
         crops_dir + " (looked for " +
         (first_missing.empty() ? std::string("their image_path") : first_missing) +
         " first): give the directory of the crop manifest that `visa extract` wrote";
}

}  // namespace

int RunStats(const cli::Args& args) {
  cli::FlagSet flags("visa stats",
                     "Prints the paper's diagnostic tables for a bank: audit diagnostics, the "
                     "visibility breakdown, the per-class table, the reliability bins, the "
                     "parse-valid rate and (with --bank) the generation cost, of a bank (--bank "
                     "DIR) or a running server (--server; without --bank the default server).",
                     "visa stats --bank bank/ --json");
  std::string bank_dir;
  bool json = false;
  app::ConnectionFlags conn;
  flags.String("bank", &bank_dir, "bank directory");
  conn.Register(&flags);
  flags.Bool("json", &json, "print JSON for scripts instead of aligned text");
  if (int rc = flags.ParseOrExit(args); rc >= 0) return rc;
  if (!bank_dir.empty() && flags.Given("server")) {
    return cli::Fail("visa stats", "give --bank DIR or --server ADDR, not both", cli::kExitUsage);
  }
  report::StatsReport report;
  bool with_cost = true;
  if (!bank_dir.empty()) {
    auto bank = OpenReadOnly(bank_dir);
    if (!bank.ok()) return cli::Fail("visa stats", bank.status());
    StatusOr<report::StatsReport> r = report::BuildStatsReport(**bank);
    if (!r.ok()) return cli::Fail("visa stats", r.status());
    report = *r;
    if (const int64_t n = report.cost.unreadable_records; n > 0) {
      std::string w = std::to_string(n) + (n == 1 ? " record does" : " records do") +
                      " not decode and " + (n == 1 ? "is" : "are") +
                      " left out of the generation cost:";
      for (const std::string& k : report.cost.unreadable_keys) w += " '" + k + "'";
      if (n > static_cast<int64_t>(report.cost.unreadable_keys.size())) w += " ...";
      cli::Warn("visa stats", w + " (`visa check --bank " + bank_dir +
                                  "` names each; `visa merge --salvage` copies the rest)");
    }
  } else {
    auto c = conn.Connect();
    if (!c.ok()) return cli::Fail("visa stats", c.status());
    StatusOr<v1::GetStatsResponse> p = (*c)->GetStats();
    if (!p.ok()) return cli::Fail("visa stats", p.status().WithContext(conn.ServerOrigin()));
    report.stats = proto_convert::StatsFromProto(*p);
    with_cost = false;
  }
  // The generation cost comes from the bank's run log, which GetStats does not carry: said,
  // not silently left out.
  const std::string no_cost =
      "not available from a server (it is read from the bank's run log): run visa stats --bank "
      "DIR on the server's bank";
  if (json) {
    nlohmann::json j = report::StatsReportToJson(report);
    if (!with_cost) j["generation_cost"] = {{"available", false}, {"note", no_cost}};
    std::cout << j.dump(2) << "\n";
  } else {
    std::cout << report::FormatStatsReport(report, with_cost);
    if (!with_cost) std::cout << "\nGeneration cost: " << no_cost << "\n";
  }
  return 0;
}

// `visa get KEY --views`: every audited view of the instance, the chosen one marked.
static int PrintViews(const std::string& bank_dir, app::ConnectionFlags& conn,
                      const std::string& key, bool json) {
  StatusOr<std::vector<AuditRecord>> views = Status::Internal("unset");
  size_t chosen = 0;
  if (!bank_dir.empty()) {
    auto bank = OpenReadOnly(bank_dir);
    if (!bank.ok()) return cli::Fail("visa get", bank.status());
    views = (*bank)->AuditsOfInstance(key, &chosen);
  } else {
    auto c = conn.Connect();
    if (!c.ok()) return cli::Fail("visa get", c.status());
    views = (*c)->GetAuditViews(key, &chosen);
  }
  if (!views.ok()) return cli::Fail("visa get", views.status());
  for (size_t i = 0; i < views->size(); ++i) {
    const AuditRecord& v = (*views)[i];
    if (json) {
      // The record's JSON object with "chosen" first.
      const std::string line = AuditRecordToJsonLine(v);
      std::cout << "{\"chosen\":" << (i == chosen ? "true" : "false") << "," << line.substr(1)
                << "\n";
      continue;
    }
    std::cout << "== view " << v.crop.view_rank << " (" << v.key() << ")"
              << (i == chosen ? "  [chosen]" : "") << "\n"
              << Readable(v) << (i + 1 < views->size() ? "\n" : "");
  }
  return 0;
}

int RunGet(const cli::Args& args) {
  cli::FlagSet flags("visa get",
                     "Prints one audit, readable (or as its JSONL line with --json), from a bank "
                     "(--bank DIR) or a running server (--server; without --bank the default "
                     "server).",
                     "visa get 0a1b2c3d4e5f --bank bank/");
  std::string bank_dir;
  bool json = false;
  std::vector<std::string> keys;
  app::ConnectionFlags conn;
  flags.String("bank", &bank_dir, "bank directory");
  conn.Register(&flags);
  bool views = false;
  flags.Bool("json", &json, "print the audit record as JSON");
  flags.Bool("views", &views,
             "print every audited view of the key's instance, marking the chosen one (with "
             "--json: one line per view, \"chosen\": true on the chosen one)");
  flags.Positional("KEY", &keys, "the audit key (the nuScenes instance token)");
  if (int rc = flags.ParseOrExit(args); rc >= 0) return rc;
  if (keys.size() != 1) {
    return cli::Fail("visa get", "expected exactly one KEY, got " + std::to_string(keys.size()),
                     cli::kExitUsage);
  }
  if (!bank_dir.empty() && flags.Given("server")) {
    return cli::Fail("visa get", "give --bank DIR or --server ADDR, not both", cli::kExitUsage);
  }
  if (views) return PrintViews(bank_dir, conn, keys[0], json);
  StatusOr<AuditRecord> r = Status::Internal("unset");
  if (!bank_dir.empty()) {
    auto bank = OpenReadOnly(bank_dir);
    if (!bank.ok()) return cli::Fail("visa get", bank.status());
    r = (*bank)->GetAudit(keys[0]);
  } else {
    auto c = conn.Connect();
    if (!c.ok()) return cli::Fail("visa get", c.status());
    r = (*c)->GetAudit(keys[0]);
  }
  if (r.status().code() == StatusCode::kNotFound) {
    // A shortened key (as a person copies it) matches nothing: keys are compared whole.
    return cli::Fail("visa get", Status::NotFound(r.status().message() +
                                                  " (keys are whole: give the full audit key, the "
                                                  "instance token as `visa export` and the gallery "
                                                  "print it)"));
  }
  if (!r.ok()) return cli::Fail("visa get", r.status());
  std::cout << (json ? AuditRecordToJsonLine(*r) + "\n" : Readable(*r));
  return 0;
}

int RunGallery(const cli::Args& args) {
  cli::FlagSet flags("visa gallery",
                     "Writes a static HTML page (index.html: disagreements, invalid audits, then "
                     "the rest, each crop with its numbers, key and reason; a confusion matrix "
                     "and a reliability plot) to look at what the teacher said. Open "
                     "OUT/index.html from the file system.",
                     "visa gallery --bank bank/ --crops crops/ --out gallery/ --disagree");
  std::string bank_dir, crops_dir, out_dir, cls, status;
  bool disagree = false;
  int64_t max_crops = 480;
  flags.String("bank", &bank_dir, "bank directory", true);
  flags.String("crops", &crops_dir,
               "directory of the crop manifest (image paths are relative to it)", true);
  flags.String("out", &out_dir, "output directory", true);
  flags.String("class", &cls, "only audits whose teacher or annotation class is this");
  flags.String("status", &status, "only audits with this status (valid|repaired|invalid|failed)");
  flags.Bool("disagree", &disagree, "only audits whose teacher class differs from the annotation");
  flags.Int("max", &max_crops, "at most this many crops (disagreements and invalid first)");
  if (int rc = flags.ParseOrExit(args); rc >= 0) return rc;
  report::GalleryOptions o;
  o.get_command = "--bank " + bank_dir;
  o.disagree_only = disagree;
  if (std::string why = GalleryFiltersOf(cls, status, max_crops, &o); !why.empty()) {
    return cli::Fail("visa gallery", why, cli::kExitUsage);
  }
  for (const std::string& why : {WrongKindOfPath("--crops", crops_dir, PathUse::kCropDirectory),
                                 WrongKindOfPath("--out", out_dir, PathUse::kPageToWrite)}) {
    if (!why.empty()) return cli::Fail("visa gallery", why, cli::kExitUsage);
  }
  auto bank = OpenReadOnly(bank_dir);
  if (!bank.ok()) return cli::Fail("visa gallery", bank.status());
  report::CropFiles files(crops_dir);
  report::CropLoader loader = files.Loader();
  // The bank a page at a time (each instance's chosen audit), never all of it in memory.
  const storage::Bank& b = **bank;
  const report::RecordScan scan = [&b](const std::function<Status(const AuditRecord&)>& fn) {
    return b.ForEachAudit({}, fn);
  };
  StatusOr<report::GallerySummary> sum = report::WriteGallery(scan, loader, out_dir, o);
  if (!sum.ok()) return cli::Fail("visa gallery", sum.status());
  // A re-audited bank holds more audits than instances; the page shows each instance's chosen
  // one, and the counts say which they count.
  const StatusOr<int64_t> counted = b.CountAudits();
  const int64_t every_view = counted.ok() ? *counted : sum->records;
  const bool views = every_view > sum->records;
  const std::string unit = views ? "instances" : "audits";
  const std::string of_views = views ? ", each by its chosen audit, of " +
                                           std::to_string(every_view) + " audits over every view"
                                     : "";
  if (sum->kept == 0) {  // an empty page is no result: say why
    std::string filters;
    if (!cls.empty()) filters += " --class " + cls;
    if (!status.empty()) filters += " --status " + status;
    if (disagree) filters += " --disagree";
    return cli::Fail("visa gallery",
                     sum->records == 0
                         ? "the bank holds no audit yet (run visa audit or visa serve first)"
                         : "none of the " + std::to_string(sum->records) + " " + unit +
                               " in the bank" + (views ? " (" + of_views.substr(2) + ")" : "") +
                               " matches" + filters +
                               ": the page is empty; drop or change a filter");
  }
  if (sum->shown > 0 && sum->missing_images == sum->shown) {
    return cli::Fail("visa gallery", NoImagesMessage(sum->shown, crops_dir, files.first_missing()));
  }
  std::cout << "gallery: " << sum->shown << " of " << sum->kept << " matching " << unit << " ("
            << sum->records << " in the bank" << of_views << ") in " << sum->sheets << " sections";
  if (sum->missing_images > 0)
    std::cout << ", " << sum->missing_images << " crops without an image";
  std::cout << "\nopen " << (std::filesystem::path(out_dir) / "index.html").string() << "\n";
  return 0;
}

}  // namespace visa::app

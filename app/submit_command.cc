#include "app/submit_command.h"

#include <filesystem>
#include <iostream>
#include <nlohmann/json.hpp>

#include "app/connection_flags.h"
#include "app/path_kinds.h"
#include "audit/limits.h"
#include "cli/errors.h"
#include "cli/interrupt.h"
#include "cli/progress_bar.h"
#include "core/record_json.h"
#include "core/relative_path.h"
#include "extract/manifest.h"
#include "fileio/regular_file.h"

namespace visa::app {
namespace {

// Room in a SubmitCrops message for the record beside its image.
constexpr int64_t kRecordAllowance = 64 << 10;

struct Totals {
  int64_t sent = 0, accepted = 0, known = 0, rejected = 0, bad_lines = 0;
  int64_t refused = 0;  // images refused here, before sending (missing, not a file, too large)
};

// The figures of the summary line, and the error that ended the run ("" when none).
nlohmann::json TotalsJson(const Totals& t, const Status& failure) {
  return {{"sent", t.sent},
          {"accepted", t.accepted},
          {"already_known", t.known},
          {"rejected", t.rejected},
          {"refused", t.refused},
          {"bad_lines", t.bad_lines},
          {"error", failure.ok() ? "" : failure.ToString()}};
}

// Adds a stream's summary; prints each rejection as manifest:line.
void AddSummary(const v1::SubmitCropsResponse& s, const std::vector<int64_t>& lines,
                const std::string& manifest, Totals* t) {
  t->accepted += s.accepted();
  t->known += s.already_known();
  t->rejected += s.rejected();
  for (const v1::Rejection& r : s.rejections()) {
    int64_t line = r.index() >= 0 && r.index() < static_cast<int64_t>(lines.size())
                       ? lines[static_cast<size_t>(r.index())]
                       : -1;
    cli::Error("visa submit", manifest + ":" + std::to_string(line) + ": rejected " +
                                  r.audit_key() + ": " + r.reason());
  }
}

// The line for an image refused here, before sending.
std::string RefusedLine(const std::string& manifest, int64_t line_no, const CropRecord& rec,
                        const Status& why) {
  std::string out = manifest + ":" + std::to_string(line_no) + ": refused " + rec.audit_key +
                    ": image_path: " + why.message();
  if (why.code() == StatusCode::kInvalidArgument &&
      why.message().find("over the limit") != std::string::npos) {
    out += " (--limits-max-image-bytes; the server's limits.max_image_bytes)";
  }
  return out;
}

// What to do after a failed run. Only a broken connection or a deadline goes away by itself; a
// refused token or a bad request fails the same way again until it is fixed.
std::string SubmitFailureHint(StatusCode c) {
  if (c == StatusCode::kUnavailable || c == StatusCode::kDeadlineExceeded ||
      c == StatusCode::kAborted || c == StatusCode::kResourceExhausted) {
    return " (rerun the same command to resume; queued crops are skipped)";
  }
  if (c == StatusCode::kPermissionDenied) {
    return " (submitting needs a writer or admin token: give one with --token-file)";
  }
  return "";
}

// Streams the crops of `manifest` (of `total` lines) in streams of `chunk`, counting into `totals`
// and showing a bar; returns the error that ended the run (Ok when none).
Status SubmitManifest(client::AuditClient& client, const std::string& manifest, int64_t chunk,
                      int64_t max_bytes_here, int64_t total, Totals* totals) {
  Totals& t = *totals;
  const std::filesystem::path base = std::filesystem::path(manifest).parent_path();
  const auto stream_deadline = std::chrono::hours(1);
  cli::Progress bar("submit", total);
  std::unique_ptr<client::CropSubmitter> stream;
  std::vector<int64_t> lines;  // manifest line of each crop in the current stream
  auto finish_stream = [&]() -> Status {
    if (!stream) return Status::Ok();
    StatusOr<v1::SubmitCropsResponse> s = stream->Finish();
    stream.reset();
    if (!s.ok()) return s.status();
    AddSummary(*s, lines, manifest, &t);
    lines.clear();
    return Status::Ok();
  };

  // An empty stream first: a token the server refuses (or no server) fails here, before any
  // image is read or sent.
  Status failure = client.StartSubmit(std::chrono::seconds(60))->Finish().status();
  extract::ManifestEnd end;
  const auto send = [&](CropRecord rec, int64_t line_no) -> Status {
    if (bar.StopRequested()) return Status::Cancelled("interrupted");
    // Only a regular file of at most max_bytes_here is read: one bad file costs its own line,
    // never the stream's (a message over the limit fails the whole stream).
    StatusOr<std::string> bytes =
        fileio::ReadRegularFile((base / rec.image_path).string(), max_bytes_here);
    if (!bytes.ok()) {
      cli::Error("visa submit", RefusedLine(manifest, line_no, rec, bytes.status()));
      ++t.refused;
      bar.Add(1);
      return Status::Ok();
    }
    if (!stream) stream = client.StartSubmit(stream_deadline);
    lines.push_back(line_no);
    if (!stream->Write(rec, std::move(*bytes))) {
      failure = finish_stream();
      if (failure.ok()) failure = Status::Unavailable("the stream broke");
      return failure;
    }
    ++t.sent;
    bar.Add(1);
    if (static_cast<int64_t>(lines.size()) >= chunk) failure = finish_stream();
    return failure;
  };
  // Each bad line is reported and skipped (the command then fails); see extract/manifest.h.
  const auto bad_line = [&](const Status& bad) {
    cli::Error("visa submit", bad.message());
    ++t.bad_lines;
    bar.Add(1);
    return Status::Ok();
  };
  Status read = failure.ok() ? extract::ReadManifest(manifest, send, bad_line, &end) : Status::Ok();
  if (failure.ok() && !read.ok() && read.code() != StatusCode::kCancelled) failure = read;
  if (!end.torn.empty()) {
    cli::Fail("visa submit", end.torn);
    bar.SetTotal(total - 1);  // the torn line was counted, and is no crop
  }
  if (failure.ok()) failure = finish_stream();
  bar.Finish();
  return failure;
}

}  // namespace

int RunSubmit(const cli::Args& args) {
  cli::FlagSet flags("visa submit",
                     "Streams the crops of a manifest to the audit server, which queues them "
                     "for auditing. Resumable: rerun the same command and crops already queued "
                     "or audited are skipped.",
                     "visa submit --server 127.0.0.1:50051 --token-file writer.token "
                     "--manifest crops/manifest.jsonl");
  ConnectionFlags conn;
  conn.Register(&flags);
  std::string manifest;
  int64_t chunk = 1000;
  int64_t max_image_bytes = audit::Limits().max_image_bytes;
  flags.String("manifest", &manifest, "JSONL of crop records (image_path relative to it)",
               /*required=*/true);
  flags.Int("chunk", &chunk, "crops per SubmitCrops stream (each ends with a summary)");
  flags.Int("limits-max-image-bytes", &max_image_bytes,
            "larger images are refused here, unread (the server's limits.max_image_bytes)");
  bool json = false;
  flags.Bool("json", &json, "print the summary's figures as JSON on stdout for scripts");
  if (int rc = flags.ParseOrExit(args); rc >= 0) return rc;
  if (chunk < 1) return cli::Fail("visa submit", "--chunk: must be >= 1", cli::kExitUsage);
  // The image and its record travel in one message of at most max_message_bytes.
  const int64_t max_bytes_here = std::min<int64_t>(
      max_image_bytes, client::ClientOptions().max_message_bytes - kRecordAllowance);
  if (max_image_bytes < 1) {
    return cli::Fail("visa submit", "--limits-max-image-bytes: must be >= 1", cli::kExitUsage);
  }

  if (std::string why = WrongKindOfPath("--manifest", manifest, PathUse::kCropManifest);
      !why.empty()) {
    return cli::Fail("visa submit", why);
  }
  if (!cli::ResolveManifestFlag("visa submit", &manifest)) return 1;
  // A first pass counts the lines for the bar, without parsing them (a parse of every line took
  // longer than sending the first crops), and finds a missing manifest before connecting.
  StatusOr<int64_t> total = extract::CountManifestLines(manifest);
  if (!total.ok()) {
    return cli::Fail("visa submit", "--manifest: " + (total.status().code() == StatusCode::kNotFound
                                                          ? "cannot read " + manifest
                                                          : total.status().message()));
  }

  StatusOr<std::unique_ptr<client::AuditClient>> client = conn.Connect();
  if (!client.ok()) return cli::Fail("visa submit", client.status(), cli::kExitUsage);
  cli::InstallInterruptHandlers();

  Totals t;
  Status failure = SubmitManifest(**client, manifest, chunk, max_bytes_here, *total, &t);
  if (json) std::cout << TotalsJson(t, failure).dump(2) << "\n";
  cli::Note("visa submit",
            std::to_string(t.sent) + " crops sent: " + std::to_string(t.accepted) + " accepted, " +
                std::to_string(t.known) + " already known, " + std::to_string(t.rejected) +
                " rejected; " + std::to_string(t.refused) +
                " refused before sending (image missing, not a regular file or too large); " +
                std::to_string(t.bad_lines) + " bad manifest lines");
  if (!failure.ok()) {
    return cli::Fail("visa submit", failure.ToString() + SubmitFailureHint(failure.code()));
  }
  if (cli::InterruptRequested()) return cli::Interrupted("visa submit");
  return t.rejected == 0 && t.bad_lines == 0 && t.refused == 0 ? 0 : 1;
}

}  // namespace visa::app

#include "app/progress_command.h"

#include <cmath>
#include <iostream>
#include <sstream>

#include "app/connection_flags.h"
#include "app/message_json.h"
#include "cli/errors.h"
#include "cli/interrupt.h"
#include "cli/progress_bar.h"

namespace visa::app {

std::string FormatProgress(const v1::Progress& p) {
  std::ostringstream o;
  o << "pending=" << p.pending() << " leased=" << p.leased() << " done=" << p.done()
    << " failed=" << p.failed() << " total=" << p.total();
  if (p.held() > 0) o << " held=" << p.held();  // views the re-audit policy has not released
  o.setf(std::ios::fixed);
  o.precision(1);
  if (p.total() > 0 && p.pending() + p.leased() == 0) {
    o << " all finished";  // the recent rate of an idle queue (0.0/s) says nothing
  } else {
    o << " rate=" << p.rate_per_s() << "/s";
    if (p.eta_s() >= 0) o << " eta=" << std::lround(p.eta_s()) << "s";
  }
  if (p.paused()) o << " paused";
  if (p.draining()) o << " draining";
  if (!p.storage_error().empty()) {
    o << "\n  STORAGE: the bank refuses writes, auditing stopped until a commit succeeds ("
      << p.answers_held() << " answers held): " << p.storage_error();
  }
  for (const v1::EndpointFigures& e : p.endpoints()) {
    o << "\n  endpoint " << e.base_url() << ": in_flight=" << e.in_flight() << "/"
      << e.max_in_flight() << " ok=" << e.successes() << " failed=" << e.failures()
      << " retried=" << e.retries() << " mean_latency=" << e.mean_latency_ms() << "ms"
      << (e.healthy() ? "" : " UNHEALTHY");
    if (!e.last_error().empty()) o << " (" << e.last_error() << ")";
  }
  return o.str();
}

namespace {

// Why a watch ended early and what it left: "the server stopped (drained) with 4 crops pending,
// 2 held; restart it to continue (UNAVAILABLE: ...)".
std::string StoppedText(const v1::Progress& last, const Status& s) {
  if (s.code() != StatusCode::kUnavailable && s.code() != StatusCode::kCancelled) {
    return s.ToString();
  }
  std::string left = std::to_string(last.pending()) + " crops pending";
  if (last.leased() > 0) left += ", " + std::to_string(last.leased()) + " leased";
  if (last.held() > 0) left += ", " + std::to_string(last.held()) + " held";
  if (last.pending() + last.leased() + last.held() == 0) left = "every crop finished";
  return std::string("the server stopped") + (last.draining() ? " (drained)" : "") + " with " +
         left + "; restart it to continue (" + s.ToString() + ")";
}

}  // namespace

int RunProgress(const cli::Args& args) {
  cli::FlagSet flags("visa progress",
                     "Shows the audit server's queue as a live bar (done + failed of all crops, "
                     "rate, ETA) until nothing is pending, or prints the figures once.",
                     "visa progress --server 127.0.0.1:50051 --token-file reader.token");
  ConnectionFlags conn;
  conn.Register(&flags);
  bool once = false, follow = false;
  int64_t interval_ms = 1000;
  flags.Bool("once", &once, "print the figures once and exit");
  flags.Bool("follow", &follow, "keep watching after the queue is empty");
  flags.Int("interval-ms", &interval_ms, "between updates (>= 100)");
  bool json = false;
  flags.Bool("json", &json,
             "print the last figures as JSON for scripts (WatchProgress's fields) instead of text");
  if (int rc = flags.ParseOrExit(args); rc >= 0) return rc;
  if (interval_ms < 100) {
    return cli::Fail("visa progress", "--interval-ms: at least 100", cli::kExitUsage);
  }
  StatusOr<std::unique_ptr<client::AuditClient>> client = conn.Connect();
  if (!client.ok()) return cli::Fail("visa progress", client.status(), cli::kExitUsage);
  if (once) {
    StatusOr<v1::Progress> p = (*client)->GetProgress();
    if (!p.ok()) return cli::Fail("visa progress", p.status().ToString());
    std::cout << (json ? MessageToJson(*p).dump(2) : FormatProgress(*p)) << "\n";
    return 0;
  }
  cli::InstallInterruptHandlers();
  std::unique_ptr<cli::Progress> bar;
  v1::Progress last;
  Status s =
      (*client)->WatchProgress(std::chrono::milliseconds(interval_ms), [&](const v1::Progress& p) {
        last = p;
        int64_t finished = p.done() + p.failed();
        if (!bar) bar = std::make_unique<cli::Progress>("audit", p.total(), finished);
        bar->SetTotal(p.total());
        bar->Set(finished);
        if (cli::InterruptRequested()) return false;
        return follow || p.total() == 0 || p.pending() + p.leased() > 0;
      });
  if (bar) bar->Finish();
  if (!s.ok() && !bar) return cli::Fail("visa progress", s.ToString());
  if (!s.ok()) {  // the figures it had, then why they stopped
    std::cout << (json ? MessageToJson(last).dump(2) : FormatProgress(last)) << "\n";
    return cli::Fail("visa progress", StoppedText(last, s));
  }
  std::cout << (json ? MessageToJson(last).dump(2) : FormatProgress(last)) << "\n";
  return cli::InterruptRequested() ? cli::kExitInterrupted : 0;
}

}  // namespace visa::app

// Structured log lines of `visa serve` and `visa audit`: one line per event on stderr, logfmt
// style,
//   ts=2026-12-14T18:30:00.123Z level=info event=serve.listening addr=127.0.0.1:50051
// Values with spaces, quotes or '=' are quoted. Secrets (tokens, API keys) are never passed here.
//
//   SetLogLevel(LogLevel::kDebug);
//   Log(LogLevel::kInfo, "worker.commit", {{"key", key}, {"status", "valid"}});
//
// Thread safety: safe from any thread; lines never interleave.
#ifndef VISA_AUDIT_LOG_H_
#define VISA_AUDIT_LOG_H_

#include <optional>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

namespace visa::audit {

enum class LogLevel { kDebug = 0, kInfo = 1, kWarn = 2, kError = 3 };

std::string_view LogLevelName(LogLevel l);  // "debug", "info", "warn", "error"
std::optional<LogLevel> LogLevelFromName(std::string_view name);

// Lines below the level are dropped. Default: kInfo.
void SetLogLevel(LogLevel l);
bool LogEnabled(LogLevel l);

using LogFields = std::vector<std::pair<std::string_view, std::string>>;
void Log(LogLevel level, std::string_view event, const LogFields& fields = {});

// A command that is no server (`visa audit`) writes its lines as text for people, not logfmt:
// "<prefix>: <event after its first '.'>: <the values, ': '-separated>", e.g.
// "visa audit: failed: 0a1b...: gave up after 3 leases: HTTP 503 ...". "" (the default) is
// logfmt. Set it before the threads that log start.
void SetLogTextPrefix(std::string prefix);
std::string FormatLogText(std::string_view prefix, std::string_view event, const LogFields& fields);

// The line Log would write (without the timestamp), for tests.
std::string FormatLogLine(LogLevel level, std::string_view event, const LogFields& fields);

}  // namespace visa::audit

#endif  // VISA_AUDIT_LOG_H_

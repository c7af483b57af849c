#include "audit/log.h"

#include <atomic>
#include <chrono>
#include <cstdio>
#include <ctime>

#include "core/mutex.h"

namespace visa::audit {
namespace {

std::atomic<int> g_level{static_cast<int>(LogLevel::kInfo)};
Mutex g_mu;                 // one line at a time on stderr
std::string g_text_prefix;  // "" = logfmt; written before the logging threads start

bool NeedsQuotes(std::string_view v) {
  if (v.empty()) return true;
  for (char c : v) {
    if (c == ' ' || c == '"' || c == '=' || c == '\\' || static_cast<unsigned char>(c) < 0x20) {
      return true;
    }
  }
  return false;
}

void AppendValue(std::string* out, std::string_view v) {
  if (!NeedsQuotes(v)) {
    out->append(v);
    return;
  }
  out->push_back('"');
  for (char c : v) {
    if (c == '"' || c == '\\') {
      out->push_back('\\');
      out->push_back(c);
    } else if (c == '\n') {
      out->append("\\n");
    } else if (static_cast<unsigned char>(c) < 0x20) {
      out->push_back('?');
    } else {
      out->push_back(c);
    }
  }
  out->push_back('"');
}

}  // namespace

std::string_view LogLevelName(LogLevel l) {
  switch (l) {
    case LogLevel::kDebug:
      return "debug";
    case LogLevel::kInfo:
      return "info";
    case LogLevel::kWarn:
      return "warn";
    case LogLevel::kError:
      return "error";
  }
  return "info";
}

std::optional<LogLevel> LogLevelFromName(std::string_view name) {
  for (LogLevel l : {LogLevel::kDebug, LogLevel::kInfo, LogLevel::kWarn, LogLevel::kError}) {
    if (name == LogLevelName(l)) return l;
  }
  return std::nullopt;
}

void SetLogLevel(LogLevel l) { g_level.store(static_cast<int>(l)); }
bool LogEnabled(LogLevel l) { return static_cast<int>(l) >= g_level.load(); }

std::string FormatLogLine(LogLevel level, std::string_view event, const LogFields& fields) {
  std::string line = "level=";
  line.append(LogLevelName(level));
  line.append(" event=");
  AppendValue(&line, event);
  for (const auto& [k, v] : fields) {
    line.push_back(' ');
    line.append(k);
    line.push_back('=');
    AppendValue(&line, v);
  }
  return line;
}

void SetLogTextPrefix(std::string prefix) { g_text_prefix = std::move(prefix); }

std::string FormatLogText(std::string_view prefix, std::string_view event,
                          const LogFields& fields) {
  const size_t dot = event.find('.');
  std::string line(prefix);
  line.append(": ");
  line.append(dot == std::string_view::npos ? event : event.substr(dot + 1));
  for (const auto& [k, v] : fields) {
    line.append(": ");
    line.append(v);
  }
  return line;
}

void Log(LogLevel level, std::string_view event, const LogFields& fields) {
  if (!LogEnabled(level)) return;
  if (!g_text_prefix.empty()) {
    const std::string text = FormatLogText(g_text_prefix, event, fields) + "\n";
    MutexLock lock(&g_mu);
    std::fwrite(text.data(), 1, text.size(), stderr);
    std::fflush(stderr);
    return;
  }
  auto now = std::chrono::system_clock::now();
  std::time_t t = std::chrono::system_clock::to_time_t(now);
  int ms = static_cast<int>(
      std::chrono::duration_cast<std::chrono::milliseconds>(now.time_since_epoch()).count() % 1000);
  std::tm tm{};
  gmtime_r(&t, &tm);
  char ts[96];
  std::snprintf(ts, sizeof ts, "ts=%04d-%02d-%02dT%02d:%02d:%02d.%03dZ ", tm.tm_year + 1900,
                tm.tm_mon + 1, tm.tm_mday, tm.tm_hour, tm.tm_min, tm.tm_sec, ms);
  std::string line = ts + FormatLogLine(level, event, fields) + "\n";
  MutexLock lock(&g_mu);
  std::fwrite(line.data(), 1, line.size(), stderr);
  std::fflush(stderr);
}

}  // namespace visa::audit

#include "cli/progress_bar.h"

#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "cli/interrupt.h"

namespace visa::cli {
namespace {

std::string Duration(double s) {
  if (!std::isfinite(s) || s < 0) return "?";
  char buf[32];
  long t = std::lround(s);
  if (t >= 3600)
    std::snprintf(buf, sizeof buf, "%ldh%02ldm", t / 3600, (t / 60) % 60);
  else if (t >= 60)
    std::snprintf(buf, sizeof buf, "%ldm%02lds", t / 60, t % 60);
  else
    std::snprintf(buf, sizeof buf, "%lds", t);
  return buf;
}

// "label [#####.....] 50/100  50.0%" on a terminal, "label: 50/100 (50.0%)" elsewhere,
// "label: 50 done" without a total: what every line starts with.
std::string Head(const std::string& label, int64_t done, int64_t total, bool tty) {
  char buf[256];
  if (total <= 0) {
    std::snprintf(buf, sizeof buf, "%s: %lld done", label.c_str(), static_cast<long long>(done));
    return buf;
  }
  const double frac = std::min(1.0, static_cast<double>(done) / static_cast<double>(total));
  if (tty) {
    constexpr int kWidth = 30;
    const int fill = static_cast<int>(frac * kWidth);
    const std::string bar = std::string(fill, '#') + std::string(kWidth - fill, '.');
    std::snprintf(buf, sizeof buf, "%s [%s] %lld/%lld %5.1f%%", label.c_str(), bar.c_str(),
                  static_cast<long long>(done), static_cast<long long>(total), 100 * frac);
  } else {
    std::snprintf(buf, sizeof buf, "%s: %lld/%lld (%.1f%%)", label.c_str(),
                  static_cast<long long>(done), static_cast<long long>(total), 100 * frac);
  }
  return buf;
}

}  // namespace

Progress::Progress(std::string label, int64_t total, int64_t start)
    : label_(std::move(label)),
      total_(total),
      done_(start),
      start_(start),
      tty_(isatty(STDERR_FILENO) == 1),
      began_(std::chrono::steady_clock::now()),
      last_draw_(began_) {}

Progress::Progress(Quiet)
    : total_(0),
      done_(0),
      start_(0),
      tty_(false),
      quiet_(true),
      began_(std::chrono::steady_clock::now()),
      last_draw_(began_) {}

Progress::~Progress() { Finish(); }

void Progress::Add(int64_t n) {
  done_ += n;
  MaybeDraw(false);
}

void Progress::Set(int64_t done) {
  done_ = done;
  MaybeDraw(false);
}

void Progress::SetTotal(int64_t total) { total_ = total; }

bool Progress::StopRequested() const { return InterruptRequested(); }

std::string Progress::Format(const std::string& label, int64_t done, int64_t total, double rate,
                             bool tty) {
  char buf[96];
  if (total > 0) {
    std::string eta = "?";
    if (rate > 0) eta = Duration(static_cast<double>(total - done) / rate);
    std::snprintf(buf, sizeof buf, " %.1f/s ETA %s", rate, eta.c_str());
  } else {
    std::snprintf(buf, sizeof buf, " %.1f/s", rate);
  }
  return Head(label, done, total, tty) + buf;
}

std::string Progress::FormatFinished(const std::string& label, int64_t done, int64_t total,
                                     int64_t new_items, double elapsed_s, bool tty) {
  const std::string head = Head(label, done, total, tty);
  if (new_items <= 0) return head + (done > 0 ? ", nothing left to do" : "");
  char buf[96];
  std::snprintf(buf, sizeof buf, " in %s, %.1f/s", Duration(elapsed_s).c_str(),
                static_cast<double>(new_items) / std::max(elapsed_s, 1e-3));
  std::string tail = buf;
  if (new_items != done) tail += " (" + std::to_string(new_items) + " this run)";
  return head + tail;
}

void Progress::MaybeDraw(bool force) {
  if (quiet_) return;
  MutexLock lock(&mu_);
  if (finished_) return;
  auto now = std::chrono::steady_clock::now();
  auto interval = tty_ ? std::chrono::milliseconds(200) : std::chrono::milliseconds(5000);
  if (!force && now - last_draw_ < interval) return;
  last_draw_ = now;
  double secs = std::chrono::duration<double>(now - began_).count();
  double rate = secs > 0 ? static_cast<double>(done_ - start_) / secs : 0;
  std::string line = Format(label_, done_, total_, rate, tty_);
  if (tty_)
    std::fprintf(stderr, "\r%s\033[K", line.c_str());
  else
    std::fprintf(stderr, "%s\n", line.c_str());
  std::fflush(stderr);
}

void Progress::Finish() {
  if (quiet_) return;
  MutexLock lock(&mu_);
  if (finished_) return;
  finished_ = true;
  const double secs =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - began_).count();
  std::string line = FormatFinished(label_, done_, total_, done_ - start_, secs, tty_);
  if (tty_)
    std::fprintf(stderr, "\r%s\033[K\n", line.c_str());
  else
    std::fprintf(stderr, "%s\n", line.c_str());
  std::fflush(stderr);
}

}  // namespace visa::cli

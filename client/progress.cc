#include "client/progress.h"

#include <unistd.h>

#include <cmath>
#include <cstdio>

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

}  // namespace

Progress::Progress(std::string label, int64_t total, int64_t start)
    : label_(std::move(label)),
      total_(total),
      done_(start),
      start_(start),
      tty_(isatty(STDERR_FILENO) == 1),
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

std::string Progress::Format(const std::string& label, int64_t done, int64_t total, double rate,
                             bool tty) {
  char buf[256];
  std::string eta = "?";
  if (total > 0 && rate > 0) eta = Duration(static_cast<double>(total - done) / rate);
  if (total > 0) {
    double frac = std::min(1.0, static_cast<double>(done) / static_cast<double>(total));
    if (tty) {
      constexpr int kWidth = 30;
      int fill = static_cast<int>(frac * kWidth);
      std::string bar(fill, '#');
      bar += std::string(kWidth - fill, '.');
      std::snprintf(buf, sizeof buf, "%s [%s] %lld/%lld %5.1f%% %.1f/s ETA %s", label.c_str(),
                    bar.c_str(), static_cast<long long>(done), static_cast<long long>(total),
                    100 * frac, rate, eta.c_str());
    } else {
      std::snprintf(buf, sizeof buf, "%s: %lld/%lld (%.1f%%) %.1f/s ETA %s", label.c_str(),
                    static_cast<long long>(done), static_cast<long long>(total), 100 * frac, rate,
                    eta.c_str());
    }
  } else {
    std::snprintf(buf, sizeof buf, "%s: %lld done %.1f/s", label.c_str(),
                  static_cast<long long>(done), rate);
  }
  return buf;
}

void Progress::MaybeDraw(bool force) {
  std::lock_guard<std::mutex> lock(mu_);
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
  MaybeDraw(true);
  std::lock_guard<std::mutex> lock(mu_);
  if (finished_) return;
  finished_ = true;
  if (tty_) std::fprintf(stderr, "\n");
}

}  // namespace visa::cli

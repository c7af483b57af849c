#include "server/ticker.h"

namespace visa::server {

Ticker::Ticker(std::chrono::milliseconds period) : period_(period), thread_([this] { Run(); }) {}

Ticker::~Ticker() {
  {
    Hold lock(&mu_);
    stop_ = true;
  }
  cv_.notify_all();
  thread_.join();
}

uint64_t Ticker::Add(Fn fn) {
  Hold lock(&mu_);
  uint64_t id = next_id_++;
  fns_.emplace(id, std::move(fn));
  return id;
}

void Ticker::Remove(uint64_t id) {
  Hold lock(&mu_);
  auto it = fns_.find(id);
  if (it != fns_.end()) it->second = nullptr;  // erased after the current tick, if any
  if (!ticking_) fns_.erase(id);
}

void Ticker::Run() {
  Hold lock(&mu_);
  while (!stop_) {
    const auto until = std::chrono::steady_clock::now() + period_;
    while (!stop_ && cv_.wait_until(mu_, until) == std::cv_status::no_timeout) {
    }
    if (stop_) break;
    auto now = std::chrono::steady_clock::now();
    ticking_ = true;
    for (auto& [id, fn] : fns_) {
      if (fn) fn(now);
    }
    ticking_ = false;
    std::erase_if(fns_, [](const auto& e) { return !e.second; });
  }
}

}  // namespace visa::server

#include "server/progress_board.h"

#include <utility>

namespace visa::server {

ProgressBoard::ProgressBoard(Fill fill) : fill_(std::move(fill)), thread_([this] { Run(); }) {}

ProgressBoard::~ProgressBoard() {
  {
    MutexLock lock(&mu_);
    stop_ = true;
  }
  cv_.NotifyAll();
  thread_.join();
}

uint64_t ProgressBoard::Subscribe(std::chrono::milliseconds interval) {
  MutexLock lock(&mu_);
  intervals_ms_.insert(interval.count());
  // The query under way, or one that started a moment ago, is as good as a new one.
  if (computing_) return generation_;
  if (generation_ > 0 && Clock::now() - started_ <= kFreshFor) return generation_ - 1;
  want_now_ = true;
  cv_.NotifyAll();
  return generation_;
}

void ProgressBoard::Unsubscribe(std::chrono::milliseconds interval) {
  MutexLock lock(&mu_);
  auto it = intervals_ms_.find(interval.count());
  if (it != intervals_ms_.end()) intervals_ms_.erase(it);
}

bool ProgressBoard::Latest(uint64_t since, Status* status, v1::Progress* out) const {
  MutexLock lock(&mu_);
  if (generation_ <= since) return false;
  *status = status_;
  *out = progress_;
  return true;
}

void ProgressBoard::Run() {
  mu_.Lock();
  while (!stop_) {
    if (intervals_ms_.empty()) {
      cv_.Wait(&mu_);
      continue;
    }
    const Clock::time_point due = started_ + std::chrono::milliseconds(*intervals_ms_.begin());
    if (!want_now_ && generation_ > 0 && Clock::now() < due) {
      cv_.WaitUntil(&mu_, due);
      continue;
    }
    want_now_ = false;
    computing_ = true;
    const Clock::time_point started = Clock::now();
    mu_.Unlock();
    // The query, with no lock held: watchers copy the last figures meanwhile.
    v1::Progress p;
    Status s = fill_(&p);
    computations_.fetch_add(1);
    mu_.Lock();
    computing_ = false;
    started_ = started;
    status_ = std::move(s);
    progress_ = std::move(p);
    ++generation_;
  }
  mu_.Unlock();
}

}  // namespace visa::server

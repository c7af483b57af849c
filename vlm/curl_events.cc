#include "vlm/curl_events.h"

#include <sys/epoll.h>
#include <sys/eventfd.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstdint>

namespace visa::vlm {

CurlEvents::~CurlEvents() {
  // The multi handle first: closing its cached connections calls OnSocket (CURL_POLL_REMOVE),
  // which needs the epoll set.
  if (multi_ != nullptr) curl_multi_cleanup(multi_);
  if (wake_fd_ >= 0) close(wake_fd_);
  if (epoll_ >= 0) close(epoll_);
}

Status CurlEvents::Open() {
  epoll_ = epoll_create1(EPOLL_CLOEXEC);
  if (epoll_ < 0) return Status::Internal("VLM client: epoll_create1 failed");
  wake_fd_ = eventfd(0, EFD_NONBLOCK | EFD_CLOEXEC);
  if (wake_fd_ < 0) return Status::Internal("VLM client: eventfd failed");
  epoll_event ev{};
  ev.events = EPOLLIN;
  ev.data.fd = wake_fd_;
  if (epoll_ctl(epoll_, EPOLL_CTL_ADD, wake_fd_, &ev) != 0) {
    return Status::Internal("VLM client: epoll_ctl(eventfd) failed");
  }
  multi_ = curl_multi_init();
  if (multi_ == nullptr) return Status::Internal("curl_multi_init failed");
  curl_multi_setopt(multi_, CURLMOPT_SOCKETFUNCTION, &CurlEvents::OnSocket);
  curl_multi_setopt(multi_, CURLMOPT_SOCKETDATA, this);
  curl_multi_setopt(multi_, CURLMOPT_TIMERFUNCTION, &CurlEvents::OnTimer);
  curl_multi_setopt(multi_, CURLMOPT_TIMERDATA, this);
  return Status::Ok();
}

int CurlEvents::OnSocket(CURL*, curl_socket_t s, int what, void* self, void*) {
  auto* me = static_cast<CurlEvents*>(self);
  if (what == CURL_POLL_REMOVE) {
    epoll_ctl(me->epoll_, EPOLL_CTL_DEL, s, nullptr);  // may be gone already: nothing to do
    return 0;
  }
  epoll_event ev{};
  ev.events = (what & CURL_POLL_IN ? EPOLLIN : 0u) | (what & CURL_POLL_OUT ? EPOLLOUT : 0u);
  ev.data.fd = s;
  if (epoll_ctl(me->epoll_, EPOLL_CTL_MOD, s, &ev) != 0 && errno == ENOENT) {
    epoll_ctl(me->epoll_, EPOLL_CTL_ADD, s, &ev);
  }
  return 0;
}

int CurlEvents::OnTimer(CURLM*, long timeout_ms, void* self) {
  auto* me = static_cast<CurlEvents*>(self);
  me->timer_set_ = timeout_ms >= 0;
  if (me->timer_set_) {
    me->timer_due_ = std::chrono::steady_clock::now() + std::chrono::milliseconds(timeout_ms);
  }
  return 0;
}

void CurlEvents::Wait(int max_ms) {
  using std::chrono::steady_clock;
  int timeout = std::max(max_ms, 0);
  if (timer_set_) {
    const auto left = timer_due_ - steady_clock::now();
    // Rounded up: waking before the timer is due would only spin.
    const auto ms = std::chrono::ceil<std::chrono::milliseconds>(left).count();
    timeout = static_cast<int>(std::clamp<int64_t>(ms, 0, timeout));
  }
  constexpr int kMaxEvents = 64;
  epoll_event events[kMaxEvents];
  const int n = epoll_wait(epoll_, events, kMaxEvents, timeout);
  int running = 0;
  for (int i = 0; i < n; ++i) {
    const int fd = events[i].data.fd;
    if (fd == wake_fd_) {
      uint64_t count;
      [[maybe_unused]] ssize_t r = read(wake_fd_, &count, sizeof count);
      continue;
    }
    const uint32_t e = events[i].events;
    int flags = 0;
    if (e & (EPOLLIN | EPOLLHUP | EPOLLRDHUP)) flags |= CURL_CSELECT_IN;
    if (e & EPOLLOUT) flags |= CURL_CSELECT_OUT;
    if (e & EPOLLERR) flags |= CURL_CSELECT_ERR;
    curl_multi_socket_action(multi_, fd, flags, &running);
  }
  if (timer_set_ && steady_clock::now() >= timer_due_) {
    timer_set_ = false;  // OnTimer may set it again from inside the call
    curl_multi_socket_action(multi_, CURL_SOCKET_TIMEOUT, 0, &running);
  }
}

void CurlEvents::Wake() {
  if (wake_fd_ < 0) return;
  const uint64_t one = 1;
  [[maybe_unused]] ssize_t r = write(wake_fd_, &one, sizeof one);
}

}  // namespace visa::vlm

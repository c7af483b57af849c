// The VLM client's libcurl multi handle, driven by socket events (curl_multi_socket_action on
// an epoll set) rather than by curl_multi_perform + curl_multi_poll. The latter walk every
// transfer on each wake: curl_multi_perform checks each transfer's socket with its own poll(2)
// call, so with 64 requests in flight one answer cost about 64 system calls (at 100 ms latency,
// 18 polls per crop and a fifth of `visa audit`'s CPU). Here curl is told which socket is ready
// and touches only the transfers on it; its timers (connect and request timeouts) come through
// CURLMOPT_TIMERFUNCTION.
//
//   CurlEvents ev;
//   VISA_RETURN_IF_ERROR(ev.Open());
//   curl_multi_add_handle(ev.multi(), easy);
//   for (;;) {
//     ev.Wait(max_ms);                       // sockets ready, a curl timer due, or Wake()
//     while (CURLMsg* m = curl_multi_info_read(ev.multi(), &left)) ...
//   }
//
// Errors: Open returns INTERNAL when the multi handle, the epoll set or the eventfd cannot be
// made. Thread safety: everything belongs to one thread (the client's event loop) except
// Wake(), which any thread may call. Ownership: owns the multi handle (cleaned up with it; the
// easy handles on it are the caller's and must be removed first).
#ifndef VISA_VLM_CURL_EVENTS_H_
#define VISA_VLM_CURL_EVENTS_H_

#include <curl/curl.h>

#include <chrono>

#include "core/status.h"

namespace visa::vlm {

class CurlEvents {
 public:
  CurlEvents() = default;
  ~CurlEvents();
  CurlEvents(const CurlEvents&) = delete;
  CurlEvents& operator=(const CurlEvents&) = delete;

  Status Open();
  CURLM* multi() const { return multi_; }  // null before Open

  // Waits at most max_ms (0: only what is ready now) for a ready socket, a due curl timer or a
  // Wake(), then lets curl act on what happened. Finished transfers are then in
  // curl_multi_info_read.
  void Wait(int max_ms);
  // Ends the current or next Wait early. Safe from any thread; a no-op before Open.
  void Wake();

 private:
  static int OnSocket(CURL* easy, curl_socket_t s, int what, void* self, void* socket_data);
  static int OnTimer(CURLM* multi, long timeout_ms, void* self);

  CURLM* multi_ = nullptr;
  int epoll_ = -1;
  int wake_fd_ = -1;  // an eventfd: readable while a wake is pending
  bool timer_set_ = false;
  std::chrono::steady_clock::time_point timer_due_{};
};

}  // namespace visa::vlm

#endif  // VISA_VLM_CURL_EVENTS_H_

#include "vlm/http_floor.h"

#include <curl/curl.h>
#include <sys/resource.h>

#include <chrono>
#include <vector>

#include "vlm/curl_events.h"

namespace visa::vlm {
namespace {

size_t Append(char* data, size_t size, size_t n, void* out) {
  static_cast<std::string*>(out)->append(data, size * n);
  return size * n;
}

double CpuSeconds() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return static_cast<double>(u.ru_utime.tv_sec + u.ru_stime.tv_sec) +
         static_cast<double>(u.ru_utime.tv_usec + u.ru_stime.tv_usec) * 1e-6;
}

struct Slot {
  CURL* easy = nullptr;
  std::string body, answer;
};

}  // namespace

StatusOr<HttpFloorTiming> MeasureHttpFloor(const std::string& base_url, int requests, int inflight,
                                           const std::function<std::string(int)>& body_of) {
  if (requests < 1 || inflight < 1) {
    return Status::InvalidArgument("HTTP floor: requests and inflight must be >= 1");
  }
  curl_global_init(CURL_GLOBAL_DEFAULT);
  CurlEvents ev;
  VISA_RETURN_IF_ERROR(ev.Open());
  curl_slist* headers = curl_slist_append(nullptr, "Content-Type: application/json");
  headers = curl_slist_append(headers, "Expect:");
  std::vector<Slot> slots(static_cast<size_t>(inflight));
  const std::string url = base_url + "/chat/completions";
  int next = 0, done = 0, ok = 0;
  auto start = [&](Slot& s) {
    s.body = body_of(next++);
    s.answer.clear();
    if (s.easy == nullptr) {
      s.easy = curl_easy_init();
      curl_easy_setopt(s.easy, CURLOPT_URL, url.c_str());
      curl_easy_setopt(s.easy, CURLOPT_HTTPHEADER, headers);
      curl_easy_setopt(s.easy, CURLOPT_WRITEFUNCTION, Append);
      curl_easy_setopt(s.easy, CURLOPT_NOSIGNAL, 1L);
      curl_easy_setopt(s.easy, CURLOPT_PRIVATE, &s);
    }
    curl_easy_setopt(s.easy, CURLOPT_POSTFIELDS, s.body.data());
    curl_easy_setopt(s.easy, CURLOPT_POSTFIELDSIZE_LARGE, static_cast<curl_off_t>(s.body.size()));
    curl_easy_setopt(s.easy, CURLOPT_WRITEDATA, &s.answer);
    curl_multi_add_handle(ev.multi(), s.easy);
  };
  const double cpu0 = CpuSeconds();
  const auto t0 = std::chrono::steady_clock::now();
  for (Slot& s : slots) {
    if (next < requests) start(s);
  }
  while (done < requests) {
    ev.Wait(100);
    int left = 0;
    while (CURLMsg* m = curl_multi_info_read(ev.multi(), &left)) {
      if (m->msg != CURLMSG_DONE) continue;
      long http = 0;
      curl_easy_getinfo(m->easy_handle, CURLINFO_RESPONSE_CODE, &http);
      if (m->data.result == CURLE_OK && http == 200) ++ok;
      ++done;
      char* priv = nullptr;
      curl_easy_getinfo(m->easy_handle, CURLINFO_PRIVATE, &priv);
      curl_multi_remove_handle(ev.multi(), m->easy_handle);
      if (next < requests) start(*reinterpret_cast<Slot*>(priv));
    }
  }
  HttpFloorTiming t;
  t.wall_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  t.cpu_seconds = CpuSeconds() - cpu0;
  for (Slot& s : slots) {
    if (s.easy != nullptr) curl_easy_cleanup(s.easy);
  }
  curl_slist_free_all(headers);
  if (ok != requests) {
    return Status::Unavailable("HTTP floor: " + std::to_string(requests - ok) + " of " +
                               std::to_string(requests) + " requests to " + url +
                               " were not answered 200");
  }
  return t;
}

}  // namespace visa::vlm

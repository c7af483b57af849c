// A positive control for CI's ThreadSanitizer gate (tools/tsan_reports.py), built only in the
// tsan tree: `tsan_gate_probe race` has two threads bump one counter without a lock (a real
// data race in project code); `tsan_gate_probe locked` does the same under a mutex.
// tools/tsan_reports_test.py's LiveTest runs both and expects the gate to fail on the first
// and pass the second.
#include <cstdio>
#include <cstring>
#include <memory>
#include <mutex>
#include <thread>

int main(int argc, char** argv) {
  const bool locked = argc > 1 && std::strcmp(argv[1], "locked") == 0;
  auto counter = std::make_unique<long>(0);
  std::mutex mu;
  auto bump = [&] {
    for (int i = 0; i < 10000; ++i) {
      if (locked) {
        std::lock_guard<std::mutex> lock(mu);
        ++*counter;
      } else {
        ++*counter;
      }
    }
  };
  std::thread a(bump), b(bump);
  a.join();
  b.join();
  std::printf("%ld\n", *counter);
  return 0;
}

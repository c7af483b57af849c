// Running real processes from tests: run to completion capturing output, or start in the
// background and signal (SIGKILL for crash tests).
//
//   RunResult r = RunProcess({"/path/visa", "version"});
//   EXPECT_EQ(r.exit_code, 0);
//   Child c = Child::Start({"/path/sim", "--port", "0"}, "/tmp/sim.log");
//   c.Kill(SIGKILL);  c.Wait();
//
// Not thread safe per object.
#ifndef VISA_TESTS_TOOLING_SUBPROCESS_H_
#define VISA_TESTS_TOOLING_SUBPROCESS_H_

#include <sys/types.h>

#include <string>
#include <vector>

namespace visa::testing {

struct RunResult {
  int exit_code = -1;  // -1 when killed by a signal
  int signal = 0;      // the signal that ended it, or 0
  std::string out;     // stdout
  std::string err;     // stderr
};

// Runs argv[0] (a path) with the arguments, feeding `input` on stdin, and waits.
RunResult RunProcess(const std::vector<std::string>& argv, const std::string& input = "");

// A child process in the background. Its stdout and stderr go to `log_path` ("" = /dev/null).
// The destructor kills (SIGKILL) and reaps a child still running.
class Child {
 public:
  static Child Start(const std::vector<std::string>& argv, const std::string& log_path = "");
  Child() = default;
  Child(Child&& o) noexcept;
  Child& operator=(Child&& o) noexcept;
  Child(const Child&) = delete;
  Child& operator=(const Child&) = delete;
  ~Child();

  pid_t pid() const { return pid_; }
  bool running();
  void Kill(int sig);
  // Waits for exit; returns the exit code, or -signal when killed by a signal.
  int Wait();

 private:
  pid_t pid_ = -1;
};

// Reads a whole file ("" when absent).
std::string ReadFile(const std::string& path);
// A fresh empty directory under $TMPDIR (or /tmp), named after `prefix`.
std::string MakeTempDir(const std::string& prefix);

// How many times slower than a plain build this test build runs: $VISA_TEST_TIME_SCALE (the
// tsan test preset sets it), 1 when unset or not a number in 1..100. A test that picks moments
// in real time (a SIGKILL after a random delay) stretches them by it, so that a sanitizer's
// slowdown does not change what those moments hit.
int TestTimeScale();

}  // namespace visa::testing

#endif  // VISA_TESTS_TOOLING_SUBPROCESS_H_

// Starting the helper processes of `visa demo` (the simulator, the server, the tools): spawn
// with inherited stdout/stderr or into a log file, wait, signal, and wait for a port file.
//
//   StatusOr<Process> p = Process::Spawn({"/path/visa_vlm_sim", "--port", "0"}, "sim.log");
//   StatusOr<int> port = WaitForPortFile("sim.port", std::chrono::seconds(20), &*p);
//   p->Terminate(std::chrono::seconds(10));   // SIGTERM, then SIGKILL after the grace
//
// Thread safety: one thread per Process object.
#ifndef VISA_APP_PROCESS_H_
#define VISA_APP_PROCESS_H_

#include <sys/types.h>

#include <chrono>
#include <string>
#include <vector>

#include "core/status.h"

namespace visa::app {

class Process {
 public:
  // argv[0] is a path. log_path "" = inherit the caller's stdout and stderr.
  static StatusOr<Process> Spawn(const std::vector<std::string>& argv,
                                 const std::string& log_path = "");
  Process() = default;
  Process(Process&& o) noexcept : pid_(o.pid_), name_(std::move(o.name_)) { o.pid_ = -1; }
  Process& operator=(Process&& o) noexcept;
  Process(const Process&) = delete;
  Process& operator=(const Process&) = delete;
  ~Process();  // SIGKILLs and reaps a child still running

  bool Running();
  // Waits for exit: the exit code, or 128 + signal.
  int Wait();
  // SIGTERM, then SIGKILL when it has not exited within `grace`. Returns its exit status.
  int Terminate(std::chrono::milliseconds grace);
  const std::string& name() const { return name_; }

 private:
  pid_t pid_ = -1;
  std::string name_;
  int status_ = -1;
};

// Runs to completion with inherited output; OK when it exits 0, else INTERNAL naming it.
Status RunToCompletion(const std::vector<std::string>& argv);

// Waits until `path` holds a port number (written by --port-file), or the process died, or
// the timeout passed.
StatusOr<int> WaitForPortFile(const std::string& path, std::chrono::milliseconds timeout,
                              Process* process);

}  // namespace visa::app

#endif  // VISA_APP_PROCESS_H_

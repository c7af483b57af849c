#include "app/process.h"

#include <fcntl.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <iostream>
#include <thread>

namespace visa::app {
namespace {

int DecodeStatus(int status) {
  if (WIFEXITED(status)) return WEXITSTATUS(status);
  if (WIFSIGNALED(status)) return 128 + WTERMSIG(status);
  return -1;
}

}  // namespace

StatusOr<Process> Process::Spawn(const std::vector<std::string>& argv,
                                 const std::string& log_path) {
  if (argv.empty()) return Status::InvalidArgument("empty command");
  if (access(argv[0].c_str(), X_OK) != 0) {
    return Status::NotFound("cannot run " + argv[0] + ": " + std::strerror(errno));
  }
  int log_fd = -1;
  if (!log_path.empty()) {
    log_fd = open(log_path.c_str(), O_WRONLY | O_CREAT | O_APPEND | O_CLOEXEC, 0644);
    if (log_fd < 0) return Status::Unavailable("cannot open " + log_path);
  }
  std::vector<char*> a;
  for (const std::string& s : argv) a.push_back(const_cast<char*>(s.c_str()));
  a.push_back(nullptr);
  // What this process printed so far comes before what the child prints (same terminal).
  std::cout.flush();
  std::cerr.flush();
  std::fflush(nullptr);
  pid_t pid = fork();
  if (pid < 0) return Status::Unavailable("fork failed");
  if (pid == 0) {
    if (log_fd >= 0) {
      dup2(log_fd, 1);
      dup2(log_fd, 2);
    }
    int devnull = open("/dev/null", O_RDONLY);
    if (devnull >= 0) dup2(devnull, 0);
    execv(a[0], a.data());
    _exit(127);
  }
  if (log_fd >= 0) close(log_fd);
  Process p;
  p.pid_ = pid;
  p.name_ = argv[0].substr(argv[0].rfind('/') + 1);
  return p;
}

Process& Process::operator=(Process&& o) noexcept {
  if (this != &o) {
    if (pid_ > 0) Terminate(std::chrono::milliseconds(0));
    pid_ = o.pid_;
    name_ = std::move(o.name_);
    o.pid_ = -1;
  }
  return *this;
}

Process::~Process() {
  if (pid_ > 0) {
    kill(pid_, SIGKILL);
    Wait();
  }
}

bool Process::Running() {
  if (pid_ <= 0) return false;
  int status = 0;
  if (waitpid(pid_, &status, WNOHANG) == 0) return true;
  status_ = DecodeStatus(status);
  pid_ = -1;
  return false;
}

int Process::Wait() {
  if (pid_ <= 0) return status_;
  int status = 0;
  while (waitpid(pid_, &status, 0) < 0 && errno == EINTR) {
  }
  status_ = DecodeStatus(status);
  pid_ = -1;
  return status_;
}

int Process::Terminate(std::chrono::milliseconds grace) {
  if (pid_ <= 0) return status_;
  kill(pid_, SIGTERM);
  auto until = std::chrono::steady_clock::now() + grace;
  while (std::chrono::steady_clock::now() < until) {
    if (!Running()) return status_;
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  if (pid_ > 0) kill(pid_, SIGKILL);
  return Wait();
}

Status RunToCompletion(const std::vector<std::string>& argv) {
  StatusOr<Process> p = Process::Spawn(argv);
  if (!p.ok()) return p.status();
  int rc = p->Wait();
  if (rc != 0) {
    std::string cmd;
    for (const std::string& s : argv) cmd += (cmd.empty() ? "" : " ") + s;
    return Status::Internal("'" + cmd + "' exited with status " + std::to_string(rc));
  }
  return Status::Ok();
}

StatusOr<int> WaitForPortFile(const std::string& path, std::chrono::milliseconds timeout,
                              Process* process) {
  auto until = std::chrono::steady_clock::now() + timeout;
  while (std::chrono::steady_clock::now() < until) {
    std::ifstream f(path);
    int port = 0;
    if (f >> port && port > 0 && port < 65536) return port;
    if (process != nullptr && !process->Running()) {
      return Status::Unavailable(process->name() + " exited before it was listening");
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  return Status::DeadlineExceeded("no port in " + path + " after " +
                                  std::to_string(timeout.count()) + " ms");
}

}  // namespace visa::app

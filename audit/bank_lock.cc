#include "audit/bank_lock.h"

#include <fcntl.h>
#include <sys/file.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <filesystem>

namespace visa::audit {

StatusOr<std::unique_ptr<BankLock>> BankLock::Acquire(const std::string& dir, bool create_dir) {
  if (create_dir) {
    std::error_code ec;
    std::filesystem::create_directories(dir, ec);
  }
  int fd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (fd < 0) {
    return Status::FailedPrecondition("cannot open the bank directory " + dir + ": " +
                                      std::strerror(errno));
  }
  if (::flock(fd, LOCK_EX | LOCK_NB) != 0) {
    const int err = errno;
    ::close(fd);
    if (err == EWOULDBLOCK) {
      return Status::FailedPrecondition(
          "another `visa serve` is working this bank (or a `visa audit`: " + dir +
          " is locked by a live process; stop it first, or open the bank read-only)");
    }
    return Status::FailedPrecondition("cannot lock " + dir + ": " + std::strerror(err));
  }
  return std::unique_ptr<BankLock>(new BankLock(fd));
}

BankLock::~BankLock() { ::close(fd_); }

}  // namespace visa::audit

// An exclusive lock on a bank for the life of the process, released by the kernel when the
// process dies (SIGKILL included). `visa serve` and `visa audit` both take it: one worker process
// works a bank at a time, so the leases it finds at start belong to a dead process and can be
// released at once (storage::Bank::ReleaseAllLeases) instead of waiting for them to expire.
//
// The lock is a flock(2) on the bank directory itself, not on a file in it: a lock file can be
// deleted (and recreated unlocked by the next process) while its holder lives, the directory
// cannot be removed while it holds the shard files. A second process is refused whatever path
// it names the directory by (a symlink, a bind mount: the lock is on the inode). flock locks
// are apart from SQLite's fcntl locks on the shard files, so the two never interfere.
//
//   StatusOr<std::unique_ptr<BankLock>> lock = BankLock::Acquire(bank_dir, /*create_dir=*/true);
//
// Errors: FAILED_PRECONDITION when another process holds it, or the directory is absent (and
// not created) or cannot be opened.
//
// Thread safety: an immutable handle.
#ifndef VISA_AUDIT_BANK_LOCK_H_
#define VISA_AUDIT_BANK_LOCK_H_

#include <memory>
#include <string>

#include "core/status.h"

namespace visa::audit {

class BankLock {
 public:
  // create_dir: make the directory first when absent (a bank about to be created).
  static StatusOr<std::unique_ptr<BankLock>> Acquire(const std::string& bank_dir, bool create_dir);
  ~BankLock();
  BankLock(const BankLock&) = delete;
  BankLock& operator=(const BankLock&) = delete;

 private:
  explicit BankLock(int fd) : fd_(fd) {}
  int fd_;
};

}  // namespace visa::audit

#endif  // VISA_AUDIT_BANK_LOCK_H_

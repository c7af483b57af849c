// An exclusive lock on <bank>/serve.lock for the life of the process, released by the kernel
// when the process dies (SIGKILL included). `visa serve` and `visa audit` both take it: one
// worker process works a bank at a time, so the leases it finds at start belong to a dead
// process and can be released at once (storage::Bank::ReleaseAllLeases) instead of waiting for
// them to expire.
//
//   StatusOr<std::unique_ptr<BankLock>> lock = BankLock::Acquire(bank_dir);
//
// Errors: FAILED_PRECONDITION when another process holds it or the file cannot be opened.
#ifndef VISA_SERVER_BANK_LOCK_H_
#define VISA_SERVER_BANK_LOCK_H_

#include <memory>
#include <string>

#include "core/status.h"

namespace visa::server {

class BankLock {
 public:
  static StatusOr<std::unique_ptr<BankLock>> Acquire(const std::string& bank_dir);
  ~BankLock();
  BankLock(const BankLock&) = delete;
  BankLock& operator=(const BankLock&) = delete;

 private:
  explicit BankLock(int fd) : fd_(fd) {}
  int fd_;
};

}  // namespace visa::server

#endif  // VISA_SERVER_BANK_LOCK_H_

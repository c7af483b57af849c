// A mutex, a scoped lock and a condition variable that clang's thread-safety analysis
// understands (core/thread_annotations.h): members marked VISA_GUARDED_BY(mu_) may only be
// touched with mu_ held, and the clang builds fail otherwise (-Wthread-safety -Werror).
//
//   Mutex mu_;
//   CondVar cv_;
//   int ready_ VISA_GUARDED_BY(mu_) = 0;
//   ...
//   MutexLock lock(&mu_);
//   while (ready_ == 0) cv_.Wait(&mu_);   // a loop, not a predicate lambda: the analysis
//                                         // cannot see that a lambda runs under the lock
//
// Thin wrappers over std::mutex and std::condition_variable; same costs, not recursive.
#ifndef VISA_CORE_MUTEX_H_
#define VISA_CORE_MUTEX_H_

#include <chrono>
#include <condition_variable>
#include <mutex>

#include "core/thread_annotations.h"

namespace visa {

class VISA_CAPABILITY("mutex") Mutex {
 public:
  Mutex() = default;
  Mutex(const Mutex&) = delete;
  Mutex& operator=(const Mutex&) = delete;

  void Lock() VISA_ACQUIRE() { mu_.lock(); }
  void Unlock() VISA_RELEASE() { mu_.unlock(); }
  bool TryLock() VISA_TRY_ACQUIRE(true) { return mu_.try_lock(); }

 private:
  friend class CondVar;
  std::mutex mu_;
};

// Holds a Mutex for its scope.
class VISA_SCOPED_CAPABILITY MutexLock {
 public:
  explicit MutexLock(Mutex* mu) VISA_ACQUIRE(mu) : mu_(mu) { mu_->Lock(); }
  ~MutexLock() VISA_RELEASE() { mu_->Unlock(); }
  MutexLock(const MutexLock&) = delete;
  MutexLock& operator=(const MutexLock&) = delete;

 private:
  Mutex* const mu_;
};

// Waits release the mutex while blocked and hold it again on return; wake-ups may be spurious,
// so wait in a loop over the condition.
class CondVar {
 public:
  void Wait(Mutex* mu) VISA_REQUIRES(mu) {
    std::unique_lock<std::mutex> lock(mu->mu_, std::adopt_lock);
    cv_.wait(lock);
    lock.release();
  }
  // Returns false when `timeout` passed without a notification.
  template <class Rep, class Period>
  bool WaitFor(Mutex* mu, std::chrono::duration<Rep, Period> timeout) VISA_REQUIRES(mu) {
    std::unique_lock<std::mutex> lock(mu->mu_, std::adopt_lock);
    const bool notified = cv_.wait_for(lock, timeout) == std::cv_status::no_timeout;
    lock.release();
    return notified;
  }
  template <class Clock, class Duration>
  bool WaitUntil(Mutex* mu, std::chrono::time_point<Clock, Duration> deadline) VISA_REQUIRES(mu) {
    std::unique_lock<std::mutex> lock(mu->mu_, std::adopt_lock);
    const bool notified = cv_.wait_until(lock, deadline) == std::cv_status::no_timeout;
    lock.release();
    return notified;
  }
  void NotifyOne() { cv_.notify_one(); }
  void NotifyAll() { cv_.notify_all(); }

 private:
  std::condition_variable cv_;
};

}  // namespace visa

#endif  // VISA_CORE_MUTEX_H_

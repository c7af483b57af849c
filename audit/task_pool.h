// A fixed number of threads that run queued tasks in order of arrival: the server's image
// checks (a crop's decode costs up to a fraction of a second) run here instead of on gRPC's
// callback threads, so that a flood of costly images delays other submissions, never the
// query path.
//
//   TaskPool pool(2);
//   pool.Run([&] { Check(crop); });   // returns at once; the task runs on one of the threads
//
// The queue holds what callers put in it: the SubmitCrops stream puts at most one crop of
// each stream in it (it reads the next crop once the check of the last is done), so it is
// bounded by the number of streams. The destructor runs every queued task, then joins.
// Thread safety: Run may be called from any thread, including from a task.
#ifndef VISA_AUDIT_TASK_POOL_H_
#define VISA_AUDIT_TASK_POOL_H_

#include <deque>
#include <functional>
#include <thread>
#include <vector>

#include "core/mutex.h"

namespace visa::audit {

class TaskPool {
 public:
  explicit TaskPool(int threads);  // at least 1
  ~TaskPool();
  TaskPool(const TaskPool&) = delete;
  TaskPool& operator=(const TaskPool&) = delete;

  void Run(std::function<void()> task) VISA_EXCLUDES(mu_);
  int threads() const { return static_cast<int>(threads_.size()); }

 private:
  void Loop() VISA_EXCLUDES(mu_);

  Mutex mu_;
  CondVar cv_;
  std::deque<std::function<void()>> queue_ VISA_GUARDED_BY(mu_);
  bool stopping_ VISA_GUARDED_BY(mu_) = false;
  std::vector<std::thread> threads_;
};

}  // namespace visa::audit

#endif  // VISA_AUDIT_TASK_POOL_H_

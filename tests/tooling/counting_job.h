// A JobControl (core/job_control.h) for tests: it records the progress a job reports and
// counts the job's stop polls, and asks the job to stop from a chosen poll on.
//
//   visa::testing::CountingJob job(/*stop_at_poll=*/3);  // polls 1 and 2: go on; 3 on: stop
//   ExtractCrops(ds, plan, o, &job);
//   EXPECT_EQ(job.polls(), 3);  EXPECT_EQ(job.done(), ...);
//
// Thread safe (atomics): a job may report and poll from several threads.
#ifndef VISA_TESTS_TOOLING_COUNTING_JOB_H_
#define VISA_TESTS_TOOLING_COUNTING_JOB_H_

#include <atomic>
#include <cstdint>

#include "core/job_control.h"

namespace visa::testing {

class CountingJob : public JobControl {
 public:
  // `stop_at_poll`: StopRequested() is true from that poll on (1: at once); 0: never.
  explicit CountingJob(int64_t stop_at_poll = 0) : stop_at_poll_(stop_at_poll) {}

  void SetTotal(int64_t t) override { total_ = t; }
  void Set(int64_t d) override { done_ = d; }
  void Add(int64_t n) override { done_ += n; }
  bool StopRequested() const override {
    const int64_t poll = ++polls_;
    return stop_at_poll_ > 0 && poll >= stop_at_poll_;
  }

  int64_t total() const { return total_; }  // -1 until SetTotal
  int64_t done() const { return done_; }
  int64_t polls() const { return polls_; }

 private:
  const int64_t stop_at_poll_;
  std::atomic<int64_t> total_{-1};
  std::atomic<int64_t> done_{0};
  mutable std::atomic<int64_t> polls_{0};
};

}  // namespace visa::testing

#endif  // VISA_TESTS_TOOLING_COUNTING_JOB_H_

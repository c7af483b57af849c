// CPU time for benchmarks that share the machine with other work: a figure per CPU-second is
// what the code costs, whatever else competes for the cores.
//
//   bench::CpuClock c;                 // this process now, and its waited-for children
//   ... work ...
//   double s = c.Seconds();            // user + system seconds used since
//
// Children count once they have exited and been waited for (getrusage RUSAGE_CHILDREN), so a
// helper process stopped before Seconds() is read is included.
// Thread safety: a plain value.
#ifndef VISA_BENCH_CPU_TIME_H_
#define VISA_BENCH_CPU_TIME_H_

#include <sys/resource.h>

namespace visa::bench {

inline double CpuSecondsOf(int who) {
  rusage u{};
  getrusage(who, &u);
  return static_cast<double>(u.ru_utime.tv_sec + u.ru_stime.tv_sec) +
         static_cast<double>(u.ru_utime.tv_usec + u.ru_stime.tv_usec) * 1e-6;
}

class CpuClock {
 public:
  CpuClock() : self_(CpuSecondsOf(RUSAGE_SELF)), children_(CpuSecondsOf(RUSAGE_CHILDREN)) {}
  double SelfSeconds() const { return CpuSecondsOf(RUSAGE_SELF) - self_; }
  double ChildrenSeconds() const { return CpuSecondsOf(RUSAGE_CHILDREN) - children_; }
  double Seconds() const { return SelfSeconds() + ChildrenSeconds(); }

 private:
  double self_, children_;
};

}  // namespace visa::bench

#endif  // VISA_BENCH_CPU_TIME_H_

// cli::Progress as the command line's JobControl: its stop request is the interrupt flag a real
// SIGINT or SIGTERM sets (and a second signal still ends the process with 130); the quiet
// one prints nothing while the bar prints its lines. The signal cases run in a child process
// (a death test), so the flag, which never clears, stays out of the other tests.
#include "cli/progress_bar.h"

#include <gtest/gtest.h>

#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <string>

#include "cli/command.h"
#include "cli/interrupt.h"

namespace visa::cli {
namespace {

// Exits 0 when every job's stop request is false before the signal and true after it.
[[noreturn]] void StopRequestFollowsTheSignal(int signal) {
  InstallInterruptHandlers();
  Progress bar("job", 10);
  Progress quiet(Progress::kQuiet);
  const JobControl* jobs[] = {&bar, &quiet};
  bool ok = true;
  for (const JobControl* j : jobs) ok = ok && !j->StopRequested() && !StopRequested(j);
  std::raise(signal);
  for (const JobControl* j : jobs) ok = ok && j->StopRequested() && StopRequested(j);
  ok = ok && InterruptRequested();
  std::fprintf(stderr, "%s\n", ok ? "stop followed the signal" : "stop did not follow");
  std::_Exit(ok ? 0 : 1);
}

TEST(ProgressJobTest, StopRequestedIsFalseUntilSigintAndTrueAfter) {
  EXPECT_EXIT(StopRequestFollowsTheSignal(SIGINT), ::testing::ExitedWithCode(0),
              "interrupted: finishing the current batch(.|\n)*stop followed the signal");
}

TEST(ProgressJobTest, StopRequestedIsTrueAfterSigterm) {
  EXPECT_EXIT(StopRequestFollowsTheSignal(SIGTERM), ::testing::ExitedWithCode(0),
              "stop followed the signal");
}

TEST(ProgressJobTest, ASecondSignalEndsTheProcessWithTheInterruptedStatus) {
  EXPECT_EXIT(
      {
        InstallInterruptHandlers();
        std::raise(SIGINT);
        std::raise(SIGINT);
        std::_Exit(0);  // not reached
      },
      ::testing::ExitedWithCode(kExitInterrupted), "");
}

TEST(ProgressJobTest, NullptrAsksNothingToStop) { EXPECT_FALSE(StopRequested(nullptr)); }

TEST(ProgressJobTest, TheQuietOnePrintsNothingAndTheBarItsLastLine) {
  ::testing::internal::CaptureStderr();
  {
    Progress quiet(Progress::kQuiet);
    quiet.SetTotal(4);
    quiet.Set(2);
    quiet.Add(2);
    quiet.Finish();
  }
  EXPECT_EQ(::testing::internal::GetCapturedStderr(), "");
  ::testing::internal::CaptureStderr();
  {
    Progress bar("job", 4);
    JobControl* job = &bar;
    job->Set(2);
    job->Add(2);
  }  // its destructor finishes it
  const std::string err = ::testing::internal::GetCapturedStderr();
  EXPECT_NE(err.find("job"), std::string::npos) << err;
  EXPECT_NE(err.find("4/4"), std::string::npos) << err;
}

}  // namespace
}  // namespace visa::cli

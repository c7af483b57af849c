// The exact line shapes of cli/errors.h and the exit status each returns.
#include "cli/errors.h"

#include <gtest/gtest.h>

namespace visa::cli {
namespace {

TEST(ErrorsTest, AFailureIsOneLineNamingTheCommandAndReturnsItsCode) {
  ::testing::internal::CaptureStderr();
  EXPECT_EQ(Fail("visa eval", "--gt g: not a directory"), 1);
  EXPECT_EQ(Fail("visa eval", Status::InvalidArgument("--rollout: bad"), kExitUsage), 2);
  EXPECT_EQ(::testing::internal::GetCapturedStderr(),
            "visa eval: --gt g: not a directory\nvisa eval: --rollout: bad\n");
}

TEST(ErrorsTest, AUsageErrorPointsAtTheCommandsHelp) {
  ::testing::internal::CaptureStderr();
  EXPECT_EQ(FailUsage("visa import", "--batch: must be in [1, 1000000]"), kExitUsage);
  EXPECT_EQ(::testing::internal::GetCapturedStderr(),
            "visa import: --batch: must be in [1, 1000000] (see 'visa import --help')\n");
}

TEST(ErrorsTest, ARunStoppedOnRequestExitsInterruptedAndAnyOtherErrorFails) {
  ::testing::internal::CaptureStderr();
  EXPECT_EQ(FailRun("visa merge", Status::Cancelled("merge interrupted")), kExitInterrupted);
  EXPECT_EQ(FailRun("visa merge", Status::DataLoss("shard 2: corrupt")), kExitFailure);
  EXPECT_EQ(Interrupted("visa extract"), kExitInterrupted);
  EXPECT_EQ(::testing::internal::GetCapturedStderr(),
            "visa merge: merge interrupted\nvisa merge: shard 2: corrupt\n"
            "visa extract: interrupted; rerun the same command to resume\n");
}

TEST(ErrorsTest, AWarningSaysSoAndErrorsAndNotesAreTheFailureShape) {
  ::testing::internal::CaptureStderr();
  Warn("visa_train_demo", "epoch 1: no box used");
  Error("visa check", "shard 1: missing");
  Note("visa export", "5 audits written to stdout");
  EXPECT_EQ(::testing::internal::GetCapturedStderr(),
            "visa_train_demo: warning: epoch 1: no box used\nvisa check: shard 1: missing\n"
            "visa export: 5 audits written to stdout\n");
}

}  // namespace
}  // namespace visa::cli

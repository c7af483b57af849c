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

TEST(ErrorsTest, AWarningSaysSo) {
  ::testing::internal::CaptureStderr();
  Warn("visa_train_demo", "epoch 1: no box used");
  EXPECT_EQ(::testing::internal::GetCapturedStderr(),
            "visa_train_demo: warning: epoch 1: no box used\n");
}

}  // namespace
}  // namespace visa::cli

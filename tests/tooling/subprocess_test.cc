#include "tests/tooling/subprocess.h"

#include <gtest/gtest.h>
#include <signal.h>

namespace visa::testing {
namespace {

TEST(SubprocessTest, RunCapturesOutputExitCodeAndStdin) {
  RunResult r = RunProcess({"/bin/sh", "-c", "cat; echo err >&2; exit 3"}, "hello");
  EXPECT_EQ(r.out, "hello");
  EXPECT_EQ(r.err, "err\n");
  EXPECT_EQ(r.exit_code, 3);
}

TEST(SubprocessTest, ChildCanBeKilled) {
  Child c = Child::Start({"/bin/sleep", "30"});
  EXPECT_TRUE(c.running());
  c.Kill(SIGKILL);
  EXPECT_EQ(c.Wait(), -SIGKILL);
}

}  // namespace
}  // namespace visa::testing

#include "audit/log.h"

#include <gtest/gtest.h>

namespace visa::audit {
namespace {

TEST(LogTest, FieldsAreLogfmtAndQuotedWhenNeeded) {
  EXPECT_EQ(FormatLogLine(LogLevel::kWarn, "worker.failed",
                          {{"key", "abc"}, {"reason", "HTTP 400: bad \"image\""}, {"n", "3"}}),
            "level=warn event=worker.failed key=abc reason=\"HTTP 400: bad \\\"image\\\"\" n=3");
  EXPECT_EQ(FormatLogLine(LogLevel::kInfo, "x", {{"empty", ""}, {"nl", "a\nb"}}),
            "level=info event=x empty=\"\" nl=\"a\\nb\"");
}

TEST(LogTest, TextLinesForACommandSayTheEventAndItsValues) {
  EXPECT_EQ(FormatLogText("visa audit", "worker.failed",
                          {{"key", "0a1b"}, {"reason", "gave up after 3 leases"}}),
            "visa audit: failed: 0a1b: gave up after 3 leases");
  EXPECT_EQ(FormatLogText("visa audit", "blocked", {}), "visa audit: blocked");
}

TEST(LogTest, LevelFilters) {
  SetLogLevel(LogLevel::kWarn);
  EXPECT_FALSE(LogEnabled(LogLevel::kInfo));
  EXPECT_TRUE(LogEnabled(LogLevel::kError));
  SetLogLevel(LogLevel::kInfo);
  EXPECT_EQ(LogLevelFromName("debug"), LogLevel::kDebug);
  EXPECT_EQ(LogLevelFromName("verbose"), std::nullopt);
}

}  // namespace
}  // namespace visa::audit

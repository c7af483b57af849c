#include "core/pixel_budget.h"

#include <gtest/gtest.h>

#include <cmath>

namespace visa {
namespace {

TEST(PixelBudget, OffOrWithinTheBudgetKeepsTheSize) {
  EXPECT_EQ(FitPixelBudget(1600, 900, 0).width, 1600);
  EXPECT_EQ(FitPixelBudget(1600, 900, 0).height, 900);
  EXPECT_EQ(FitPixelBudget(100, 50, 5000).width, 100);
  EXPECT_EQ(FitPixelBudget(100, 50, 5000).height, 50);
  EXPECT_EQ(FitPixelBudget(100, 50, 1 << 30).width, 100);
}

TEST(PixelBudget, OverTheBudgetFitsItKeepingTheAspectRatio) {
  for (auto [w, h, budget] :
       {std::tuple{1600, 900, int64_t{640 * 640}}, std::tuple{37, 1200, int64_t{10000}},
        std::tuple{999, 998, int64_t{7}}, std::tuple{4000, 3, int64_t{1000}}}) {
    PixelSize s = FitPixelBudget(w, h, budget);
    SCOPED_TRACE(std::to_string(w) + "x" + std::to_string(h) + " in " + std::to_string(budget));
    EXPECT_LE(static_cast<int64_t>(s.width) * s.height, budget);
    EXPECT_GE(s.width, 1);
    EXPECT_GE(s.height, 1);
    // The aspect ratio within the rounding of one pixel on each side.
    if (s.width > 1 && s.height > 1) {
      EXPECT_NEAR(static_cast<double>(s.width) / s.height, static_cast<double>(w) / h,
                  static_cast<double>(w) / h * (1.0 / s.width + 1.0 / s.height) + 1e-9);
    }
    // And the largest such size: one pixel more on each side is over the budget.
    EXPECT_GT(static_cast<int64_t>(s.width + 1) * (s.height + 1), budget);
  }
  PixelSize s = FitPixelBudget(1600, 900, 640 * 640);
  EXPECT_EQ(s.width, 853);
  EXPECT_EQ(s.height, 480);
}

}  // namespace
}  // namespace visa

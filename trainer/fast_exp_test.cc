#include "trainer/fast_exp.h"

#include <gtest/gtest.h>

#include <cmath>
#include <vector>

namespace visa::trainer {
namespace {

TEST(FastExpTest, MatchesStdExpToDoublePrecision) {
  std::vector<double> x;
  for (double v = -707.5; v <= 0; v += 0.0137) x.push_back(v);
  for (double v : {0.0, -0.0, -1e-300, -0.34657359027997264, -0.6931471805599453, -1.0}) {
    x.push_back(v);
  }
  std::vector<double> y = x;
  ExpInPlace(y.data(), y.size());
  for (size_t i = 0; i < x.size(); ++i) {
    ASSERT_NEAR(y[i], std::exp(x[i]), 4e-16 * std::exp(x[i])) << x[i];
  }
}

TEST(FastExpTest, PositiveInputsAndTails) {
  std::vector<double> x = {1.5, -3.0, 700.0, -1.0, -900.0, 1000.0};
  ExpInPlace(x.data(), x.size());
  EXPECT_NEAR(x[0], std::exp(1.5), 1e-15 * std::exp(1.5));
  EXPECT_NEAR(x[2], std::exp(700.0), 1e-15 * std::exp(700.0));
  EXPECT_TRUE(std::isfinite(x[5]));
  EXPECT_NEAR(x[1], std::exp(-3.0), 1e-16);
  std::vector<double> tail = {-900, -900, -900, -900, -1};
  ExpInPlace(tail.data(), tail.size());
  EXPECT_LT(tail[0], 1e-300);
  EXPECT_GE(tail[0], 0);
}

}  // namespace
}  // namespace visa::trainer

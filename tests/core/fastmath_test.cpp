#include "softankle/core/fastmath.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "softankle/core/random.hpp"

using namespace softankle;

namespace {
// Distance in units of the last place between two finite doubles of the same sign.
double ulps(double a, double b) {
  if (a == b) return 0.0;
  return std::abs(a - b) / std::abs(std::nextafter(b, 0.0) - b);
}
}  // namespace

TEST(FastMath, ExpAgreesWithTheLibraryOverItsRange) {
  Rng rng(3);
  double worst = 0.0;
  for (int i = 0; i < 200000; ++i) {
    const double x = rng.uniform(-708.0, 709.0);
    worst = std::max(worst, ulps(exp_inline(x), std::exp(x)));
  }
  for (int i = 0; i < 200000; ++i) {  // the small arguments the plant uses most
    const double x = rng.uniform(-2.0, 2.0);
    worst = std::max(worst, ulps(exp_inline(x), std::exp(x)));
  }
  EXPECT_LE(worst, 4.0);
  EXPECT_EQ(exp_inline(0.0), 1.0);
  EXPECT_EQ(exp_inline(1.0), std::exp(1.0));
}

TEST(FastMath, ExpEdgesBehaveAsTheLibrary) {
  EXPECT_TRUE(std::isnan(exp_inline(std::numeric_limits<double>::quiet_NaN())));
  EXPECT_EQ(exp_inline(std::numeric_limits<double>::infinity()), std::numeric_limits<double>::infinity());
  EXPECT_EQ(exp_inline(-std::numeric_limits<double>::infinity()), 0.0);
  EXPECT_EQ(exp_inline(800.0), std::numeric_limits<double>::infinity());
  EXPECT_EQ(exp_inline(-800.0), 0.0);
  EXPECT_NEAR(exp_inline(-708.0) / std::exp(-708.0), 1.0, 1e-15);
  EXPECT_NEAR(exp_inline(709.0) / std::exp(709.0), 1.0, 1e-15);
}

TEST(FastMath, TanhAgreesWithTheLibraryOnBothSidesOfItsBranches) {
  Rng rng(5);
  double worst = 0.0;
  for (int i = 0; i < 300000; ++i) {
    // Log-uniform magnitudes from 1e-12 to 30 cover the series, the exponential branch and the saturation.
    const double y = (rng.uniform() < 0.5 ? -1.0 : 1.0) * std::pow(10.0, rng.uniform(-12.0, 1.5));
    worst = std::max(worst, ulps(tanh_inline(y), std::tanh(y)));
  }
  EXPECT_LE(worst, 8.0);
  for (double y : {0.25, std::nextafter(0.25, 0.0), 19.0, std::nextafter(19.0, 0.0)}) {
    EXPECT_LE(ulps(tanh_inline(y), std::tanh(y)), 8.0) << y;
    EXPECT_EQ(tanh_inline(-y), -tanh_inline(y)) << y;
  }
  EXPECT_EQ(tanh_inline(0.0), 0.0);
  EXPECT_TRUE(std::signbit(tanh_inline(-0.0)));
  EXPECT_EQ(tanh_inline(50.0), 1.0);
  EXPECT_EQ(tanh_inline(-std::numeric_limits<double>::infinity()), -1.0);
  EXPECT_TRUE(std::isnan(tanh_inline(std::numeric_limits<double>::quiet_NaN())));
}

// Odd, monotonic and bounded by 1: what the friction smoothing needs of it.
TEST(FastMath, TanhIsMonotonicAcrossItsBranchPoints) {
  for (double centre : {0.25, 19.0}) {
    double prev = tanh_inline(centre - 1e-3);
    for (int i = 1; i <= 2000; ++i) {
      const double y = centre - 1e-3 + 1e-6 * i;
      const double t = tanh_inline(y);
      EXPECT_GE(t, prev) << y;
      EXPECT_LE(t, 1.0);
      prev = t;
    }
  }
}

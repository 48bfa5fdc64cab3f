#include "softankle/core/fastmath.hpp"

#include <gtest/gtest.h>

#include <algorithm>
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
  EXPECT_LE(worst, 2.0);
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
  EXPECT_LE(worst, 5.0);
  for (double y : {0.25, std::nextafter(0.25, 0.0), 19.0, std::nextafter(19.0, 0.0)}) {
    EXPECT_LE(ulps(tanh_inline(y), std::tanh(y)), 5.0) << y;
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

// The table of 2^(j/64) that exp_inline scales by, computed at compile time.
TEST(FastMath, ExpTableHoldsThePowersOfTwo) {
  for (int j = 0; j < 64; ++j) {
    EXPECT_LE(ulps(detail::kExp2Table.v[j], std::exp2(j / 64.0)), 1.0) << j;
  }
  EXPECT_EQ(detail::kExp2Table.v[0], 1.0);
}

// Where the reduced argument changes table entry or power of two: k ln2/64 for whole k, and its neighbours.
TEST(FastMath, ExpIsAccurateAtItsReductionPoints) {
  double worst = 0.0;
  for (int k = -64 * 20; k <= 64 * 20; ++k) {
    const double x0 = k * (0.6931471805599453 / 64);
    for (double x : {std::nextafter(x0, -1e9), x0, std::nextafter(x0, 1e9), x0 + 0.5 * (0.6931471805599453 / 64)}) {
      worst = std::max(worst, ulps(exp_inline(x), std::exp(x)));
    }
  }
  EXPECT_LE(worst, 2.0);
}

TEST(FastMath, SinCosAgreeWithTheLibrary) {
  Rng rng(7);
  double worst = 0.0;
  auto check = [&](double x) {
    double s = 0.0, c = 0.0;
    sincos_inline(x, &s, &c);
    worst = std::max({worst, ulps(s, std::sin(x)), ulps(c, std::cos(x))});
    EXPECT_EQ(sin_inline(x), s);
    EXPECT_EQ(cos_inline(x), c);
  };
  for (int i = 0; i < 200000; ++i) check(rng.uniform(-4.0, 4.0));   // the poses and valve arguments
  for (int i = 0; i < 200000; ++i) check(rng.uniform(-1e3, 1e3));   // profile phases over long runs
  for (int i = 0; i < 50000; ++i) check(rng.uniform(-1e5, 1e5));
  EXPECT_LE(worst, 2.0);
}

// Close to a multiple of pi/2 one of the two is small, and the reduction must keep its relative accuracy.
TEST(FastMath, SinCosKeepTheirAccuracyNearMultiplesOfHalfPi) {
  double worst = 0.0;
  for (int k = -60000; k <= 60000; k += 7) {
    double x = k * 1.5707963267948966;
    for (int step = 0; step < 3; ++step) {
      for (double y : {x, -x}) {
        double s = 0.0, c = 0.0;
        sincos_inline(y, &s, &c);
        worst = std::max({worst, ulps(s, std::sin(y)), ulps(c, std::cos(y))});
      }
      x = std::nextafter(x, 1e9);
    }
  }
  EXPECT_LE(worst, 2.0);
}

TEST(FastMath, SinCosEdgesBehaveAsTheLibrary) {
  constexpr double kInf = std::numeric_limits<double>::infinity();
  double s = 0.0, c = 0.0;
  sincos_inline(0.0, &s, &c);
  EXPECT_EQ(s, 0.0);
  EXPECT_FALSE(std::signbit(s));
  EXPECT_EQ(c, 1.0);
  sincos_inline(-0.0, &s, &c);
  EXPECT_TRUE(std::signbit(s));
  EXPECT_EQ(c, 1.0);
  for (double x : {std::numeric_limits<double>::quiet_NaN(), kInf, -kInf}) {
    sincos_inline(x, &s, &c);
    EXPECT_TRUE(std::isnan(s)) << x;
    EXPECT_TRUE(std::isnan(c)) << x;
  }
  for (double x : {2e5, -3.7e9, 1e300}) {  // beyond the reduction's range: the library's own values
    EXPECT_EQ(sin_inline(x), std::sin(x)) << x;
    EXPECT_EQ(cos_inline(x), std::cos(x)) << x;
  }
  EXPECT_EQ(sin_inline(1.5707963267948966), 1.0);
  EXPECT_LE(ulps(cos_inline(3.141592653589793), -1.0), 0.0);
}

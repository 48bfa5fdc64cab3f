#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "softankle/core/random.hpp"
#include "softankle/core/types.hpp"

using namespace softankle;

TEST(Types, UnitConversionsRoundTrip) {
  EXPECT_DOUBLE_EQ(rad2deg(deg2rad(37.5)), 37.5);
  EXPECT_DOUBLE_EQ(pa2bar(bar2pa(4.2)), 4.2);
  EXPECT_DOUBLE_EQ(mpa2pa(0.9), 9e5);
}

TEST(Types, InRangeRejectsNaN) {
  EXPECT_TRUE(in_range(1.0, 0.0, 2.0));
  EXPECT_FALSE(in_range(3.0, 0.0, 2.0));
  EXPECT_FALSE(in_range(std::numeric_limits<double>::quiet_NaN(), 0.0, 2.0));
}

TEST(Random, SameSeedSameStreamDifferentSeedDifferent) {
  Rng a(42), b(42), c(43);
  for (int i = 0; i < 100; ++i) {
    const double x = a.normal();
    EXPECT_EQ(x, b.normal());
    (void)c;
  }
  Rng d(42), e(43);
  int differ = 0;
  for (int i = 0; i < 10; ++i) differ += d.next_u64() != e.next_u64();
  EXPECT_EQ(differ, 10);
}

TEST(Random, NormalHasUnitVariance) {
  Rng r(7);
  double s = 0, s2 = 0;
  const int n = 200000;
  for (int i = 0; i < n; ++i) {
    const double x = r.normal();
    s += x;
    s2 += x * x;
  }
  EXPECT_NEAR(s / n, 0.0, 0.01);
  EXPECT_NEAR(s2 / n, 1.0, 0.01);
}

// The ziggurat's layers, wedges and tail together give the normal law: the fourth moment, the mass beyond 1, 2
// and 3 sigma, and the tail beyond the ziggurat's R = 3.44 (P(|x| > 3.5) = 4.65e-4), each within 4 standard errors.
TEST(Random, NormalHasTheNormalShapeAndTails) {
  Rng r(11);
  const int n = 2000000;
  double m4 = 0;
  int beyond1 = 0, beyond2 = 0, beyond3 = 0, beyond35 = 0, negative_tail = 0;
  for (int i = 0; i < n; ++i) {
    const double x = r.normal();
    ASSERT_TRUE(std::isfinite(x));
    m4 += x * x * x * x;
    const double a = std::abs(x);
    beyond1 += a > 1.0;
    beyond2 += a > 2.0;
    beyond3 += a > 3.0;
    beyond35 += a > 3.5;
    negative_tail += x < -3.5;
  }
  auto near = [n](int count, double p) {
    const double se = std::sqrt(p * (1 - p) / n);
    return std::abs(static_cast<double>(count) / n - p) < 4.0 * se;
  };
  EXPECT_NEAR(m4 / n, 3.0, 0.03);
  EXPECT_TRUE(near(beyond1, 0.3173105)) << beyond1;
  EXPECT_TRUE(near(beyond2, 0.0455003)) << beyond2;
  EXPECT_TRUE(near(beyond3, 0.0026998)) << beyond3;
  EXPECT_TRUE(near(beyond35, 4.6525e-4)) << beyond35;
  EXPECT_TRUE(near(negative_tail, 2.32629e-4)) << negative_tail;
}

#pragma once
// Inline exponential and hyperbolic tangent for the plant's hot path (docs/performance.md). They are accurate to a
// few units in the last place (tests/core/fastmath_test.cpp checks them against the C library over their whole
// range), and being inline and branch-light they let the compiler overlap the three muscles' evaluations, which
// library calls do not. NaN propagates; overflow gives +inf and underflow 0, as std::exp does.
#include <bit>
#include <cmath>
#include <cstdint>

namespace softankle {

/// e^x. Range reduction x = k ln 2 + r with |r| <= ln 2 / 2, e^r by its Taylor series to r^13 (truncation below
/// 1.2e-17), scaled by 2^k through the exponent bits. Outside [-708, 709] (and for NaN) it defers to std::exp.
inline double exp_inline(double x) noexcept {
  if (!(x >= -708.0 && x <= 709.0)) return std::exp(x);
  constexpr double kLog2e = 1.4426950408889634;
  constexpr double kLn2Hi = 6.93147180369123816490e-01;  // ln 2 split so that k * kLn2Hi is exact
  constexpr double kLn2Lo = 1.90821492927058770002e-10;
  constexpr double kRound = 6755399441055744.0;  // 1.5 * 2^52: adding and subtracting it rounds to an integer
  const double k = (x * kLog2e + kRound) - kRound;
  const double r = (x - k * kLn2Hi) - k * kLn2Lo;
  const double r2 = r * r, r4 = r2 * r2, r8 = r4 * r4;
  const double p01 = 1.0 + r, p23 = 1.0 / 2 + r * (1.0 / 6), p45 = 1.0 / 24 + r * (1.0 / 120);
  const double p67 = 1.0 / 720 + r * (1.0 / 5040), p89 = 1.0 / 40320 + r * (1.0 / 362880);
  const double pab = 1.0 / 3628800 + r * (1.0 / 39916800), pcd = 1.0 / 479001600 + r * (1.0 / 6227020800);
  const double p = ((p01 + r2 * p23) + r4 * (p45 + r2 * p67)) + r8 * ((p89 + r2 * pab) + r4 * pcd);
  // 2^k for k in [-1022, 1023]; x in [-708, 709] keeps k inside.
  const auto bits = static_cast<std::uint64_t>(static_cast<std::int64_t>(k) + 1023) << 52;
  return p * std::bit_cast<double>(bits);
}

/// tanh(y) from one exponential: (1 - e) / (1 + e) with e = e^{-2|y|}; below |y| = 0.25, where 1 - e would cancel,
/// by its odd series to y^21 (truncation below 3e-18 relative); +-1 past |y| = 19 (where tanh rounds to +-1); NaN
/// stays NaN.
inline double tanh_inline(double y) noexcept {
  const double a = std::abs(y);
  double t = 0.0;
  if (a < 0.25) {
    // tanh a = a (1 + c1 a^2 + c2 a^4 + ...), c_n = 2^{2n+2} (2^{2n+2} - 1) B_{2n+2} / (2n+2)!.
    const double z = a * a, z2 = z * z, z4 = z2 * z2, z8 = z4 * z4;
    constexpr double c1 = -1.0 / 3, c2 = 2.0 / 15, c3 = -17.0 / 315, c4 = 62.0 / 2835, c5 = -1382.0 / 155925;
    constexpr double c6 = 21844.0 / 6081075, c7 = -929569.0 / 638512875, c8 = 6404582.0 / 10854718875;
    constexpr double c9 = -443861162.0 / 1856156927625, c10 = 18888466084.0 / 194896477400625;
    const double p = ((1.0 + z * c1) + z2 * (c2 + z * c3)) + z4 * ((c4 + z * c5) + z2 * (c6 + z * c7)) +
                     z8 * ((c8 + z * c9) + z2 * c10);
    t = a * p;
  } else if (a < 19.0) {
    const double e = exp_inline(-2.0 * a);
    t = (1.0 - e) / (1.0 + e);
  } else if (a >= 19.0) {
    t = 1.0;
  } else {
    return y;  // NaN
  }
  return std::copysign(t, y);
}

}  // namespace softankle

#pragma once
// Inline exponential, hyperbolic tangent, sine and cosine for the plant's hot path (docs/performance.md). They are
// accurate to a few units in the last place (tests/core/fastmath_test.cpp checks them against the C library over
// their whole range), and being inline and branch-light they let the compiler overlap the three muscles'
// evaluations, which library calls do not. NaN propagates; overflow gives +inf and underflow 0, as std::exp does.
#include <bit>
#include <cmath>
#include <cstdint>

namespace softankle {

namespace detail {
/// 2^(j/64) for j = 0..63, computed at compile time: e^(j ln2 / 64) by its Taylor series in long double (to 1e-19,
/// then rounded to double; tests/core/fastmath_test.cpp checks each entry against std::exp2).
struct Exp2Table {
  double v[64];
  constexpr Exp2Table() : v{} {
    constexpr long double kLn2 = 0.693147180559945309417232121458176568L;
    for (int j = 0; j < 64; ++j) {
      const long double y = kLn2 * j / 64;
      long double term = 1.0L, sum = 1.0L;
      for (int n = 1; n < 40; ++n) {
        term *= y / n;
        sum += term;
      }
      v[j] = static_cast<double>(sum);
    }
  }
};
inline constexpr Exp2Table kExp2Table{};
}  // namespace detail

/// e^x. Range reduction x = (64 m + j) ln2/64 + r with |r| <= ln2/128 (ln2/64 in two parts, so that k times the first
/// is exact), e^r - 1 by its Taylor series to r^6 (truncation below 4e-20), times 2^(j/64) from a table and 2^m through
/// the exponent bits. Outside [-708, 709] (and for NaN) it defers to std::exp.
inline double exp_inline(double x) noexcept {
  if (!(x >= -708.0 && x <= 709.0)) return std::exp(x);
  constexpr double k64Log2e = 92.332482616893656877;              // 64 / ln 2
  constexpr double kLn2Hi = 6.93147180369123816490e-01 / 64;      // ln2 / 64: 32 bits, k * kLn2Hi is exact
  constexpr double kLn2Lo = 1.90821492927058770002e-10 / 64;      // the rest
  constexpr double kRound = 6755399441055744.0;  // 1.5 * 2^52: adding and subtracting it rounds to an integer
  const double k = (x * k64Log2e + kRound) - kRound;
  const double r = (x - k * kLn2Hi) - k * kLn2Lo;
  const double r2 = r * r, r4 = r2 * r2;
  // e^r - 1, so that 2^(j/64) e^r = t + t (e^r - 1) rounds once, at the end.
  const double q = (r + r2 * (1.0 / 2 + r * (1.0 / 6))) + r4 * ((1.0 / 24 + r * (1.0 / 120)) + r2 * (1.0 / 720));
  const auto ki = static_cast<std::int64_t>(k);
  const double t = detail::kExp2Table.v[ki & 63];
  // 2^m for m = floor(k / 64) in [-1022, 1022]; x in [-708, 709] keeps it there.
  const auto bits = static_cast<std::uint64_t>((ki >> 6) + 1023) << 52;
  return (t + t * q) * std::bit_cast<double>(bits);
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

namespace detail {
/// sin r and cos r for |r| <= pi/4 (a little beyond is harmless), by their Taylor series to r^17 and r^16
/// (truncation below 1e-19), summed as r + r z P(z) and as w + ((1 - w) - z/2 + z^2 Q(z)) with w = 1 - z/2, so
/// that the leading term is added last and rounds once.
inline double sin_kernel(double r) noexcept {
  const double z = r * r, z2 = z * z, z4 = z2 * z2;
  constexpr double s1 = -1.0 / 6, s2 = 1.0 / 120, s3 = -1.0 / 5040, s4 = 1.0 / 362880, s5 = -1.0 / 39916800;
  constexpr double s6 = 1.0 / 6227020800.0, s7 = -1.0 / 1307674368000.0, s8 = 1.0 / 355687428096000.0;
  const double ps = ((s1 + z * s2) + z2 * (s3 + z * s4)) + z4 * ((s5 + z * s6) + z2 * (s7 + z * s8));
  // Below 2^-26, sin r rounds to r; taking r there also keeps the sign of -0.
  return std::abs(r) < 0x1p-26 ? r : r + (r * z) * ps;
}
inline double cos_kernel(double r) noexcept {
  const double z = r * r, z2 = z * z, z4 = z2 * z2;
  constexpr double c2 = 1.0 / 24, c3 = -1.0 / 720, c4 = 1.0 / 40320, c5 = -1.0 / 3628800;
  constexpr double c6 = 1.0 / 479001600, c7 = -1.0 / 87178291200.0, c8 = 1.0 / 20922789888000.0;
  const double pc = ((c2 + z * c3) + z2 * (c4 + z * c5)) + z4 * ((c6 + z * c7) + z2 * c8);
  const double hz = 0.5 * z, w = 1.0 - hz;
  return w + (((1.0 - w) - hz) + z2 * pc);
}

/// x = k pi/2 + r for |x| <= 1e5, with pi/2 in four parts (Cody and Waite; k times each of the first two is exact
/// for |k| < 2^20, and the last keeps r accurate where x is close to a multiple of pi/2). Returns k mod 4.
inline int reduce_half_pi(double x, double* r) noexcept {
  constexpr double k2OverPi = 6.36619772367581382433e-01;
  constexpr double kPio2_1 = 1.57079632673412561417e+00;   // the first 33 bits of pi/2
  constexpr double kPio2_2 = 6.07710050630396597660e-11;   // the next 33 bits
  constexpr double kPio2_3 = 2.02226624871116645580e-21;   // the next 53
  constexpr double kPio2_4 = 8.47842766036889956997e-32;   // the rest
  constexpr double kRound = 6755399441055744.0;            // 1.5 * 2^52: adding and subtracting it rounds
  const double k = (x * k2OverPi + kRound) - kRound;
  *r = (((x - k * kPio2_1) - k * kPio2_2) - k * kPio2_3) - k * kPio2_4;
  return static_cast<int>(static_cast<std::int64_t>(k) & 3);
}
}  // namespace detail

/// sin x and cos x together: the reduction to |r| <= pi/4, the kernels above, and the quadrant k mod 4. Accurate to
/// a few units in the last place for |x| <= 1e5 (tests/core/fastmath_test.cpp); beyond that, and for NaN and
/// infinities, it defers to the library.
inline void sincos_inline(double x, double* s, double* c) noexcept {
  if (!(std::abs(x) <= 1e5)) {
    *s = std::sin(x);
    *c = std::cos(x);
    return;
  }
  double r = 0.0;
  const int quadrant = detail::reduce_half_pi(x, &r);
  const double sr = detail::sin_kernel(r), cr = detail::cos_kernel(r);
  switch (quadrant) {
    case 0: *s = sr; *c = cr; break;
    case 1: *s = cr; *c = -sr; break;
    case 2: *s = -sr; *c = -cr; break;
    default: *s = -cr; *c = sr; break;
  }
}

/// sin x, as sincos_inline gives it, with only the kernel the quadrant needs.
inline double sin_inline(double x) noexcept {
  if (!(std::abs(x) <= 1e5)) return std::sin(x);
  double r = 0.0;
  const int quadrant = detail::reduce_half_pi(x, &r);
  const double v = (quadrant & 1) ? detail::cos_kernel(r) : detail::sin_kernel(r);
  return (quadrant & 2) ? -v : v;
}

/// cos x, as sincos_inline gives it, with only the kernel the quadrant needs.
inline double cos_inline(double x) noexcept {
  if (!(std::abs(x) <= 1e5)) return std::cos(x);
  double r = 0.0;
  const int quadrant = detail::reduce_half_pi(x, &r);
  const double v = (quadrant & 1) ? detail::sin_kernel(r) : detail::cos_kernel(r);
  return (quadrant == 1 || quadrant == 2) ? -v : v;
}

}  // namespace softankle

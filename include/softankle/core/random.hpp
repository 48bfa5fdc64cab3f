#pragma once
// Seeded, allocation-free random numbers with results that depend only on the seed (not on the standard
// library's distribution implementations): xoshiro256** seeded by splitmix64, normals by the ziggurat method
// (Marsaglia and Tsang 2000, in Doornik's 2005 form with 128 layers): one 64-bit draw per normal in 98.8 % of
// draws, against a logarithm, a square root and a sine-cosine pair per two normals for Box-Muller.
#include <array>
#include <cmath>
#include <cstdint>

namespace softankle {

class Rng {
 public:
  explicit Rng(std::uint64_t seed = 1) { reseed(seed); }
  void reseed(std::uint64_t seed) {
    std::uint64_t x = seed;
    for (auto& s : s_) s = splitmix64(&x);
  }
  std::uint64_t next_u64() {
    const std::uint64_t result = rotl(s_[1] * 5, 7) * 9;
    const std::uint64_t t = s_[1] << 17;
    s_[2] ^= s_[0];
    s_[3] ^= s_[1];
    s_[1] ^= s_[2];
    s_[0] ^= s_[3];
    s_[2] ^= t;
    s_[3] = rotl(s_[3], 45);
    return result;
  }
  /// Uniform in [0, 1).
  double uniform() { return static_cast<double>(next_u64() >> 11) * 0x1.0p-53; }
  double uniform(double lo, double hi) { return lo + (hi - lo) * uniform(); }
  /// Standard normal. The layer's core (98.8 % of draws) is inline; the wedges and the tail are not.
  double normal() {
    const std::uint64_t bits = next_u64();
    const auto i = static_cast<std::size_t>(bits & 127u);                     // layer: the low 7 bits
    const double u = 2.0 * (static_cast<double>(bits >> 11) * 0x1.0p-53) - 1.0;  // (-1, 1): the top 53 bits
    if (std::abs(u) < kZiggurat.ratio[i]) return u * kZiggurat.x[i];          // inside the layer's core
    return normal_outside_core(i, u);
  }
  double normal(double sigma) { return sigma * normal(); }

  /// Derives an independent stream seed from a base seed and a stream id.
  static std::uint64_t derive(std::uint64_t seed, std::uint64_t stream) {
    std::uint64_t x = seed ^ (0x9E3779B97F4A7C15ull * (stream + 1));
    return splitmix64(&x);
  }

 private:
  static std::uint64_t rotl(std::uint64_t x, int k) { return (x << k) | (x >> (64 - k)); }
  static std::uint64_t splitmix64(std::uint64_t* x) {
    std::uint64_t z = (*x += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
  }
  static constexpr double kR = 3.442619855899;        // start of the tail
  static constexpr double kV = 9.91256303526217e-3;   // area of each layer
  struct Ziggurat {
    std::array<double, 129> x{};    // layer edges, x[1] = R, x[128] = 0 (x[0] = V / f(R): the base's width)
    std::array<double, 128> ratio{};  // x[i + 1] / x[i]
    Ziggurat() {
      double f = std::exp(-0.5 * kR * kR);
      x[0] = kV / f;
      x[1] = kR;
      x[128] = 0.0;
      for (std::size_t i = 2; i < 128; ++i) {
        x[i] = std::sqrt(-2.0 * std::log(kV / x[i - 1] + f));
        f = std::exp(-0.5 * x[i] * x[i]);
      }
      for (std::size_t i = 0; i < 128; ++i) ratio[i] = x[i + 1] / x[i];
    }
  };
  // Built once at static initialisation (no guard on the hot path). No static initialiser draws normals.
  static inline const Ziggurat kZiggurat{};
  // A draw that fell outside its layer's core: the wedge test, or the tail for the base layer; a rejected wedge
  // point starts the draw again.
  [[gnu::noinline]] double normal_outside_core(std::size_t i, double u) {
    for (;;) {
      if (i == 0) return tail(u < 0.0);
      const Ziggurat& z = kZiggurat;
      const double x = u * z.x[i];
      const double f0 = std::exp(-0.5 * (z.x[i] * z.x[i] - x * x));
      const double f1 = std::exp(-0.5 * (z.x[i + 1] * z.x[i + 1] - x * x));
      if (f1 + uniform() * (f0 - f1) < 1.0) return x;
      const std::uint64_t bits = next_u64();
      i = static_cast<std::size_t>(bits & 127u);
      u = 2.0 * (static_cast<double>(bits >> 11) * 0x1.0p-53) - 1.0;
      if (std::abs(u) < z.ratio[i]) return u * z.x[i];
    }
  }
  // Beyond R (Marsaglia 1964).
  double tail(bool negative) {
    double x = 0.0, y = 0.0;
    do {
      double u1 = uniform(), u2 = uniform();
      while (u1 <= 0.0) u1 = uniform();
      while (u2 <= 0.0) u2 = uniform();
      x = std::log(u1) / kR;
      y = std::log(u2);
    } while (-2.0 * y < x * x);
    return negative ? x - kR : kR - x;
  }
  std::uint64_t s_[4]{};
};

}  // namespace softankle

#pragma once
// Static force models of the pneumatic muscle behind one interface (docs/actuators.md section 1). Pressure in Pa,
// contraction kappa as a fraction (0.1 = 10 %), force in N. Every model is affine in p at fixed kappa:
// F = A(kappa) p + B(kappa); force() clamps at 0 (a muscle cannot push), pressure() inverts the unclamped law.
// NaN inputs give NaN outputs (they are not hidden behind a clamp), so that callers' finiteness checks catch them.
#include <algorithm>
#include <cmath>
#include <limits>
#include <string>

#include "softankle/core/fastmath.hpp"
#include "softankle/core/types.hpp"
#include "softankle/model/params.hpp"

namespace softankle::model {

/// F(p, kappa) >= 0 [N] for the model selected in params.kind.
double muscle_force(const MuscleParams& m, double pressure_pa, double contraction) noexcept;
/// Coefficients of the affine law at kappa: F_unclamped = slope * p + offset.
void muscle_affine(const MuscleParams& m, double contraction, double* slope_n_per_pa, double* offset_n) noexcept;
/// Inverse: the pressure p [Pa] at which F(p, kappa) = force. Not clamped to the pressure range; returns NaN only
/// where the law has no pressure dependence (slope <= 0), which the callers treat as infeasible.
double muscle_pressure(const MuscleParams& m, double force_n, double contraction) noexcept;
/// The largest force at this contraction: F(max_pressure, kappa), capped at the rated force [N].
double muscle_max_force(const MuscleParams& m, double contraction) noexcept;
/// Parses "sarosi", "tondu-lopez", "chou-hannaford"; returns false for anything else (and leaves *out alone).
bool parse_muscle_model(const std::string& name, MuscleModelKind* out);
const char* to_string(MuscleModelKind k) noexcept;

/// Hysteresis state of one muscle (Bouc-Wen form, rate-independent): z in [-1, 1].
/// dz/dt = (kappa_dot / width) (1 - z sgn(kappa_dot) |z|^0) -> z follows sgn(kappa_dot) over a contraction width.
/// Returns 0 when hysteresis is switched off or the width is not positive.
double hysteresis_rate(const EffectsParams& e, double z, double contraction_rate) noexcept;
/// The plant force is F_static (1 - band z) - damping * L_n * kappa_dot, clamped at 0 (z is clamped to [-1, 1];
/// each term only when its effect is switched on). kappa_dot > 0: the muscle shortens.
double plant_muscle_force(const MuscleParams& m, const EffectsParams& e, double pressure_pa, double contraction,
                          double contraction_rate, double hysteresis_z) noexcept;

// Inline definitions: the plant evaluates these for each muscle at every RK4 stage.
namespace detail {

// Sarosi's fit works in bar and percent: F = (a p + b) e^{c k} + d p k + e p + f. With p_bar = 1e-5 p_pa and
// k_pct = 100 kappa, the law is affine in p_pa with slope 1e-5 (a e^{c k} + d k + e) and offset b e^{c k} + f.
inline void sarosi_affine(const MuscleParams::Sarosi& s, double contraction, double* slope,
                          double* offset) noexcept {
  const double k_pct = 100.0 * contraction;
  const double ex = exp_inline(s.c * k_pct);
  *slope = 1e-5 * (s.a * ex + s.d * k_pct + s.e);
  *offset = s.b * ex + s.f;
}

// Tondu-Lopez: F = pi r0^2 p [a (1 - k kappa)^2 - b]. (1 - k kappa) is held at 0 past kappa = 1/k so that the law
// cannot rise again at absurd contractions (it has long been clamped to zero force by then).
inline void tondu_affine(const MuscleParams::TonduLopez& t, double contraction, double* slope,
                         double* offset) noexcept {
  const double tan0 = std::tan(t.alpha0_rad);
  const double sin0 = std::sin(t.alpha0_rad);
  const double a = 3.0 / (tan0 * tan0);
  const double b = 1.0 / (sin0 * sin0);
  double x = 1.0 - t.k * contraction;
  if (x < 0.0) x = 0.0;  // NaN passes through unchanged
  *slope = kPi * t.r0_m * t.r0_m * (a * x * x - b);
  *offset = 0.0;
}

// Chou-Hannaford: F = p b^2 (3 cos^2 theta - 1) / (4 pi n^2) with cos theta = L / b, i.e. p (3 L^2 - b^2) / (4 pi n^2),
// L = L_n (1 - kappa) held at >= 0.
inline void chou_affine(const MuscleParams& m, double contraction, double* slope, double* offset) noexcept {
  const auto& c = m.chou;
  double len = m.nominal_length_m * (1.0 - contraction);
  if (len < 0.0) len = 0.0;
  *slope = (3.0 * len * len - c.thread_length_m * c.thread_length_m) / (4.0 * kPi * c.turns * c.turns);
  *offset = 0.0;
}

}  // namespace detail

inline void muscle_affine(const MuscleParams& m, double contraction, double* slope_n_per_pa,
                          double* offset_n) noexcept {
  double slope = std::numeric_limits<double>::quiet_NaN();
  double offset = std::numeric_limits<double>::quiet_NaN();
  switch (m.kind) {
    case MuscleModelKind::kSarosi:
      detail::sarosi_affine(m.sarosi, contraction, &slope, &offset);
      break;
    case MuscleModelKind::kTonduLopez:
      detail::tondu_affine(m.tondu, contraction, &slope, &offset);
      break;
    case MuscleModelKind::kChouHannaford:
      detail::chou_affine(m, contraction, &slope, &offset);
      break;
  }
  if (slope_n_per_pa != nullptr) *slope_n_per_pa = slope;
  if (offset_n != nullptr) *offset_n = offset;
}

inline double muscle_force(const MuscleParams& m, double pressure_pa, double contraction) noexcept {
  double slope = 0.0;
  double offset = 0.0;
  muscle_affine(m, contraction, &slope, &offset);
  const double f = slope * pressure_pa + offset;
  if (std::isnan(f)) return f;
  return f > 0.0 ? f : 0.0;
}

inline double hysteresis_rate(const EffectsParams& e, double z, double contraction_rate) noexcept {
  if (!e.hysteresis || !(e.hysteresis_width > 0.0)) return 0.0;
  if (contraction_rate == 0.0) return 0.0;
  const double s = contraction_rate > 0.0 ? 1.0 : -1.0;  // NaN rate falls to -1 and gives a NaN rate below
  return contraction_rate * (1.0 / e.hysteresis_width) * (1.0 - z * s);
}

inline double plant_muscle_force(const MuscleParams& m, const EffectsParams& e, double pressure_pa,
                                 double contraction, double contraction_rate, double hysteresis_z) noexcept {
  double f = muscle_force(m, pressure_pa, contraction);
  if (e.hysteresis) {
    const double z = std::isnan(hysteresis_z) ? hysteresis_z : std::clamp(hysteresis_z, -1.0, 1.0);
    f *= 1.0 - e.hysteresis_band * z;
  }
  if (e.muscle_damping) f -= e.muscle_damping_ns_per_m * m.nominal_length_m * contraction_rate;
  if (std::isnan(f)) return f;
  return f > 0.0 ? f : 0.0;
}

}  // namespace softankle::model

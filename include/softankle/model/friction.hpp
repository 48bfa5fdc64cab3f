#pragma once
// Friction in the transmission and the joint (docs/actuators.md section 4), smooth so that RK4 can integrate it.
#include <cmath>

#include "softankle/core/fastmath.hpp"
#include "softankle/core/types.hpp"
#include "softankle/model/params.hpp"

namespace softankle::model {

/// Capstan: the wire tension at the platform for muscle tension `muscle_tension` and wire speed l_dot
/// (l_dot < 0: the muscle hauls the wire in, friction opposes it and the platform sees less tension;
/// l_dot > 0: the platform pulls the wire out and sees more): T = T_m e^{mu wrap tanh(l_dot / v0)}.
/// Returns T_m when pulley friction is switched off; a non-positive v0 gives the sharp sign (no smoothing).
/// Inline (below): the plant evaluates it 27 times per control period.
inline double capstan_platform_tension(const EffectsParams& e, double muscle_tension,
                                       double wire_speed_m_s) noexcept;
/// Hooke-joint friction torque (viscous + smoothed Coulomb), opposing qd [N m]:
/// tau_f,j = -(c_j qd_j + F_c,j tanh(qd_j / w0)); zero when joint friction is switched off.
inline Vec2 joint_friction_torque(const EffectsParams& e, const Vec2& qd) noexcept;

namespace detail {
/// tanh(x / scale), or the sign of x when the scale is not positive.
inline double smooth_sign(double x, double scale) noexcept {
  if (scale > 0.0) return tanh_inline(x * (1.0 / scale));  // 1/scale is hoisted out of the callers' loops
  if (x > 0.0) return 1.0;
  if (x < 0.0) return -1.0;
  return x;  // 0 or NaN
}
}  // namespace detail

inline double capstan_platform_tension(const EffectsParams& e, double muscle_tension,
                                       double wire_speed_m_s) noexcept {
  if (!e.pulley_friction) return muscle_tension;
  const double x = e.pulley_mu * e.pulley_wrap_rad * detail::smooth_sign(wire_speed_m_s, e.pulley_velocity_scale_m_s);
  if (std::abs(x) <= 0.25) {
    // e^x by its Taylor series to x^9 (relative error below 3e-13 for |x| <= 0.25; mu wrap is 0.157 by default),
    // evaluated in Estrin's scheme so that the products run in parallel instead of in one chain of nine.
    const double x2 = x * x, x4 = x2 * x2, x8 = x4 * x4;
    const double p01 = 1.0 + x, p23 = 1.0 / 2 + x * (1.0 / 6), p45 = 1.0 / 24 + x * (1.0 / 120);
    const double p67 = 1.0 / 720 + x * (1.0 / 5040), p89 = 1.0 / 40320 + x * (1.0 / 362880);
    const double ex = (p01 + x2 * p23) + x4 * (p45 + x2 * p67) + x8 * p89;
    return muscle_tension * ex;
  }
  return muscle_tension * exp_inline(x);
}

inline Vec2 joint_friction_torque(const EffectsParams& e, const Vec2& qd) noexcept {
  if (!e.joint_friction) return Vec2::Zero();
  Vec2 tau;
  for (int j = 0; j < 2; ++j) {
    tau(j) = -(e.joint_viscous(j) * qd(j) +
               e.joint_coulomb(j) * detail::smooth_sign(qd(j), e.joint_velocity_scale_rad_s));
  }
  return tau;
}

}  // namespace softankle::model

#pragma once
// Electro-pneumatic regulator + muscle volume (docs/actuators.md section 3): voltage <-> pressure map, the
// pressure-dependent first order plus dead time, clamps and the supply limit, and the catalogue accuracy errors.
#include <array>
#include <cmath>
#include <cstddef>
#include <limits>

#include "softankle/core/types.hpp"
#include "softankle/model/params.hpp"

namespace softankle::model {

/// Commanded pressure [Pa] for a voltage (clamped to the voltage range first; NaN gives NaN).
double valve_pressure_from_voltage(const ValveParams& v, double voltage) noexcept;
/// Voltage for a commanded pressure [Pa] (clamped to the voltage range; NaN gives NaN).
double valve_voltage_from_pressure(const ValveParams& v, double pressure_pa) noexcept;
/// Time constant and dead time at pressure p [s], linear interpolation in the table, held at its ends.
/// The time constant is multiplied by time_constant_scale; the dead time is not scaled.
/// (Inline, below, with valve_pressure_rate: the plant evaluates them for each muscle at every RK4 stage.)
inline double valve_time_constant(const ValveParams& v, double pressure_pa) noexcept;
inline double valve_dead_time(const ValveParams& v, double pressure_pa) noexcept;
/// The pressure the muscle settles to for a (delayed) command: clamped to [0, min(supply, muscle clamp)].
/// A NaN command or a NaN/negative supply gives 0 (vent): a supply loss is a fault, not a crash.
double valve_target_pressure(const ValveParams& v, double commanded_pa, double supply_pa) noexcept;
/// dp/dt of the first-order lag toward the target, (target - p) / tau(p), with tau taken at the present pressure.
inline double valve_pressure_rate(const ValveParams& v, double pressure_pa, double target_pa) noexcept;

namespace detail {
// Linear interpolation in a table sorted by pressure, held at its ends.
template <std::size_t N>
inline double interpolate(const std::array<double, N>& xs, const std::array<double, N>& ys, double x) noexcept {
  static_assert(N >= 1);
  if (std::isnan(x)) return std::numeric_limits<double>::quiet_NaN();
  if (x <= xs[0]) return ys[0];
  if (x >= xs[N - 1]) return ys[N - 1];
  std::size_t i = 1;
  while (i < N - 1 && x > xs[i]) ++i;
  const double span = xs[i] - xs[i - 1];
  if (!(span > 0.0)) return ys[i];
  const double t = (x - xs[i - 1]) / span;
  return ys[i - 1] + t * (ys[i] - ys[i - 1]);
}

}  // namespace detail

inline double valve_time_constant(const ValveParams& v, double pressure_pa) noexcept {
  return v.time_constant_scale * detail::interpolate(v.table_pressure_pa, v.time_constant_s, pressure_pa);
}

inline double valve_dead_time(const ValveParams& v, double pressure_pa) noexcept {
  return detail::interpolate(v.table_pressure_pa, v.dead_time_s, pressure_pa);
}

inline double valve_pressure_rate(const ValveParams& v, double pressure_pa, double target_pa) noexcept {
  const double tau = valve_time_constant(v, pressure_pa);
  return (target_pa - pressure_pa) / tau;
}

/// Fixed-capacity delay line of commanded pressures, sampled once per control period. Allocation-free.
class DelayLine {
 public:
  static constexpr std::size_t kCapacity = 256;
  /// Fills the whole history with `value`.
  void reset(double value) noexcept;
  /// Appends the newest sample.
  void push(double value) noexcept;
  /// The value `delay_samples` samples ago (fractional, linear interpolation; clamped to the history:
  /// delays below 0 or NaN give the newest sample, delays beyond kCapacity - 1 the oldest).
  /// (Inline: the plant reads each valve's line at every sub-step.)
  double delayed(double delay_samples) const noexcept {
    constexpr double kMax = static_cast<double>(kCapacity - 1);
    double d = delay_samples;
    if (!(d > 0.0)) d = 0.0;  // negative or NaN: the newest sample
    if (d >= kMax) return buf_[(head_ + 1) % kCapacity];  // the oldest
    const auto i = static_cast<std::size_t>(d);  // d in [0, kMax): truncation is floor
    const double frac = d - static_cast<double>(i);
    const std::size_t newer = (head_ + kCapacity - i) % kCapacity;
    const std::size_t older = (head_ + kCapacity - i - 1) % kCapacity;
    if (frac == 0.0) return buf_[newer];
    return (1.0 - frac) * buf_[newer] + frac * buf_[older];
  }
 private:
  std::array<double, kCapacity> buf_{};
  std::size_t head_ = 0;  ///< index of the newest sample
};

/// Full scale of the regulator [Pa]: pressure_at_max_pa (0.9 MPa for the ITV2050).
double valve_full_scale(const ValveParams& v) noexcept;

/// Static error of a regulator (plant only): linearity as a fixed bow over the range, repeatability as a seeded
/// offset, hysteresis as a direction-dependent half band. Returns the pressure the regulator actually regulates to:
///   p = p_c + linearity_fs FS sin(pi p_c / FS) + r FS - sgn(direction) hysteresis_fs FS / 2, held at >= 0,
/// with p_c the command clamped to [0, FS], r = repeat_offset_fs clamped to +-repeatability_fs (a fraction of full
/// scale that the caller draws once per valve, seeded), direction > 0 for a rising command, < 0 falling, 0 none.
double valve_accuracy_error(const ValveParams& v, double commanded_pa, double repeat_offset_fs,
                            int direction) noexcept;

/// What the plant's regulator regulates to for a command `commanded_pa` (plant only; `softankle identify` predicts
/// with the same). The hysteresis is a play (backlash) of width hysteresis_fs FS on the command: `*play_pa` is the
/// play's output, which stays where it is while the command moves within half the band of it and is dragged along
/// at half the band behind it otherwise,
///   y = clamp(y_prev, p_c - hysteresis_fs FS / 2, p_c + hysteresis_fs FS / 2),
/// and the regulator regulates to valve_accuracy_error's pressure with y in place of p_c - sgn(direction) band / 2:
/// on a monotonic command the same as valve_accuracy_error with the command's direction (the major loop); a command
/// that turns back moves the pressure only once it has crossed the band (the minor loops), and a constant command
/// holds whatever side it came from. |hysteresis_fs| is the band. Updates *play_pa (not on a NaN command); start it
/// at the regulator's settled command (the plant: the starting pressure).
double valve_regulated_command(const ValveParams& v, double commanded_pa, double repeat_offset_fs,
                               double* play_pa) noexcept;

}  // namespace softankle::model

#include "softankle/model/valve.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include "softankle/core/fastmath.hpp"

namespace softankle::model {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

}  // namespace

double valve_pressure_from_voltage(const ValveParams& v, double voltage) noexcept {
  if (std::isnan(voltage)) return kNaN;
  const double u = std::clamp(voltage, v.voltage_min_v, v.voltage_max_v);
  const double t = (u - v.voltage_min_v) / (v.voltage_max_v - v.voltage_min_v);
  return v.pressure_at_min_pa + t * (v.pressure_at_max_pa - v.pressure_at_min_pa);
}

double valve_voltage_from_pressure(const ValveParams& v, double pressure_pa) noexcept {
  if (std::isnan(pressure_pa)) return kNaN;
  const double t = (pressure_pa - v.pressure_at_min_pa) / (v.pressure_at_max_pa - v.pressure_at_min_pa);
  const double u = v.voltage_min_v + t * (v.voltage_max_v - v.voltage_min_v);
  return std::clamp(u, v.voltage_min_v, v.voltage_max_v);
}

double valve_target_pressure(const ValveParams& v, double commanded_pa, double supply_pa) noexcept {
  double hi = v.muscle_clamp_pa;
  if (!(supply_pa >= 0.0)) {
    hi = 0.0;
  } else if (supply_pa < hi) {
    hi = supply_pa;
  }
  if (!(hi > 0.0)) return 0.0;
  if (!(commanded_pa > 0.0)) return 0.0;  // negative or NaN command: vent
  return commanded_pa < hi ? commanded_pa : hi;
}


void DelayLine::reset(double value) noexcept {
  buf_.fill(value);
  head_ = 0;
}

void DelayLine::push(double value) noexcept {
  head_ = (head_ + 1) % kCapacity;
  buf_[head_] = value;
}

double valve_full_scale(const ValveParams& v) noexcept { return v.pressure_at_max_pa; }

namespace {

// The regulator's errors at the clamped command pc other than the hysteresis: the linearity's bow and the offset.
double bow_and_offset(const ValveParams& v, double pc, double fs, double repeat_offset_fs) noexcept {
  const double lin = v.linearity_fs * fs * sin_inline(kPi * pc / fs);
  const double rmax = std::abs(v.repeatability_fs);
  const double r = std::isnan(repeat_offset_fs) ? 0.0 : std::clamp(repeat_offset_fs, -rmax, rmax);
  return lin + r * fs;
}

}  // namespace

double valve_accuracy_error(const ValveParams& v, double commanded_pa, double repeat_offset_fs,
                            int direction) noexcept {
  if (std::isnan(commanded_pa)) return kNaN;
  const double fs = valve_full_scale(v);
  if (!(fs > 0.0)) return commanded_pa;
  const double pc = std::clamp(commanded_pa, 0.0, fs);
  const double dir = direction > 0 ? 1.0 : (direction < 0 ? -1.0 : 0.0);
  const double hyst = -dir * 0.5 * v.hysteresis_fs * fs;
  const double p = pc + bow_and_offset(v, pc, fs, repeat_offset_fs) + hyst;
  return p > 0.0 ? p : 0.0;
}

double valve_regulated_command(const ValveParams& v, double commanded_pa, double repeat_offset_fs,
                               double* play_pa) noexcept {
  if (std::isnan(commanded_pa)) return kNaN;
  const double fs = valve_full_scale(v);
  if (!(fs > 0.0)) return commanded_pa;
  const double pc = std::clamp(commanded_pa, 0.0, fs);
  const double half = 0.5 * std::abs(v.hysteresis_fs) * fs;
  const double y = std::isfinite(*play_pa) ? std::clamp(*play_pa, pc - half, pc + half) : pc;
  *play_pa = y;
  const double p = y + bow_and_offset(v, pc, fs, repeat_offset_fs);
  return p > 0.0 ? p : 0.0;
}

}  // namespace softankle::model

// The parameter checks of the trajectories (each kind's parameters, sampled data, the approach, the CSV reader's
// options, the motion limits) and the checks a run makes of a whole trajectory before it starts.
#include "trajectory_checks.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <utility>

namespace softankle::control {

namespace detail {

std::string num(double x) { return fmt::format("{:.6g}", x); }
std::string deg(double rad) { return num(rad2deg(rad)); }
std::string pose_deg(const Vec2& q) { return fmt::format("({}, {}) deg", deg(q[0]), deg(q[1])); }

namespace {

/// Collects parameter problems and throws them together.
class Problems {
 public:
  explicit Problems(std::string prefix) : prefix_(std::move(prefix)) {}
  void add(const std::string& field, const std::string& value, const std::string& issue,
           const std::string& expected) {
    list_.push_back({"", prefix_ + field, value, expected, 0, issue});
  }
  /// x finite and (x > 0 if positive, x >= 0 if non_negative).
  void finite(const std::string& field, double x, const char* unit) {
    if (!std::isfinite(x)) add(field, num(x), "not a finite number", fmt::format("a finite number [{}]", unit));
  }
  void positive(const std::string& field, double x, const char* unit) {
    if (!(x > 0.0 && std::isfinite(x)))
      add(field, num(x), "must be positive and finite", fmt::format("a finite number > 0 [{}]", unit));
  }
  void non_negative(const std::string& field, double x, const char* unit) {
    if (!(x >= 0.0 && std::isfinite(x)))
      add(field, num(x), "must be non-negative and finite", fmt::format("a finite number >= 0 [{}]", unit));
  }
  void finite2(const std::string& field, const Vec2& v, const char* unit) {
    for (int i = 0; i < 2; ++i) finite(fmt::format("{}[{}]", field, i), v[i], unit);
  }
  void non_negative2(const std::string& field, const Vec2& v, const char* unit) {
    for (int i = 0; i < 2; ++i) non_negative(fmt::format("{}[{}]", field, i), v[i], unit);
  }
  void throw_if_any() {
    if (!list_.empty()) throw Error(std::move(list_));
  }

 private:
  std::string prefix_;
  std::vector<Problem> list_;
};

}  // namespace

// ---------------------------------------------------------------------------------------------------------------
// Parameters

void check_params(const HoldParams& p) {
  Problems pr("HoldParams.");
  pr.finite2("q_rad", p.q_rad, "rad");
  pr.positive("duration_s", p.duration_s, "s");
  pr.throw_if_any();
}

void check_params(const StepParams& p) {
  Problems pr("StepParams.");
  pr.finite2("q0_rad", p.q0_rad, "rad");
  pr.finite2("q1_rad", p.q1_rad, "rad");
  pr.positive("duration_s", p.duration_s, "s");
  if (!(0.0 <= p.t_step_s && p.t_step_s <= p.duration_s))
    pr.add("t_step_s", num(p.t_step_s), "the step must lie within the trajectory",
           fmt::format("a time in [0, duration_s = {}] s", num(p.duration_s)));
  pr.throw_if_any();
}

void check_params(const SineParams& p) {
  Problems pr("SineParams.");
  pr.finite2("amplitude_rad", p.amplitude_rad, "rad");
  pr.non_negative2("frequency_hz", p.frequency_hz, "Hz");
  pr.finite2("phase_rad", p.phase_rad, "rad");
  pr.finite2("offset_rad", p.offset_rad, "rad");
  pr.positive("duration_s", p.duration_s, "s");
  pr.throw_if_any();
}

void check_params(const PaperSineParams& p) {
  Problems pr("PaperSineParams.");
  pr.finite("amplitude_rad", p.amplitude_rad, "rad");
  pr.positive("frequency_hz", p.frequency_hz, "Hz");
  pr.positive("duration_s", p.duration_s, "s");
  pr.throw_if_any();
}

void check_params(const AxisExerciseParams& p) {
  Problems pr("AxisExerciseParams.");
  pr.finite("centre_rad", p.centre_rad, "rad");
  pr.non_negative("amplitude_rad", p.amplitude_rad, "rad");
  pr.positive("frequency_hz", p.frequency_hz, "Hz");
  pr.finite("phase_rad", p.phase_rad, "rad");
  pr.finite("other_axis_rad", p.other_axis_rad, "rad");
  pr.positive("duration_s", p.duration_s, "s");
  pr.throw_if_any();
}

void check_params(const CircumductionParams& p) {
  Problems pr("CircumductionParams.");
  pr.finite2("centre_rad", p.centre_rad, "rad");
  pr.non_negative2("radius_rad", p.radius_rad, "rad");
  pr.positive("frequency_hz", p.frequency_hz, "Hz");
  pr.finite("phase_rad", p.phase_rad, "rad");
  pr.positive("duration_s", p.duration_s, "s");
  pr.throw_if_any();
}

void check_samples(const std::vector<double>& t_s, const std::vector<Vec2>& q_rad) {
  Problems pr("samples.");
  if (t_s.size() != q_rad.size())
    pr.add("size", fmt::format("{} times, {} poses", t_s.size(), q_rad.size()), "sizes differ",
           "as many poses as times");
  if (t_s.size() < 2) pr.add("size", fmt::format("{}", t_s.size()), "too few samples", "at least 2 samples");
  pr.throw_if_any();
  for (std::size_t i = 0; i < t_s.size(); ++i) {
    if (!std::isfinite(t_s[i])) pr.add(fmt::format("t_s[{}]", i), num(t_s[i]), "not finite", "a finite time [s]");
    if (!q_rad[i].allFinite())
      pr.add(fmt::format("q_rad[{}]", i), pose_deg(q_rad[i]), "not finite", "finite angles [rad]");
    if (i > 0 && !(t_s[i] > t_s[i - 1]))
      pr.add(fmt::format("t_s[{}]", i), num(t_s[i]), "time not strictly increasing",
             fmt::format("a time > t_s[{}] = {} s", i - 1, num(t_s[i - 1])));
  }
  pr.throw_if_any();
}

void check_approach(const Vec2& start_rad, double T_approach_s) {
  Problems pr("approach.");
  pr.finite2("start_rad", start_rad, "rad");
  pr.non_negative("T_approach_s", T_approach_s, "s");
  pr.throw_if_any();
}

void check_params(const CsvOptions& o) {
  Problems pr("CsvOptions.");
  pr.non_negative("rom_margin_rad", o.rom_margin_rad, "rad");
  pr.positive("min_rate_hz", o.min_rate_hz, "Hz");
  pr.positive("max_rate_hz", o.max_rate_hz, "Hz");
  if (o.min_rate_hz > o.max_rate_hz)
    pr.add("min_rate_hz", num(o.min_rate_hz), "greater than max_rate_hz",
           fmt::format("at most max_rate_hz = {} Hz", num(o.max_rate_hz)));
  if (!(0.0 <= o.rate_tolerance && o.rate_tolerance < 1.0))
    pr.add("rate_tolerance", num(o.rate_tolerance), "out of range", "a fraction in [0, 1)");
  pr.positive("max_speed_rad_s", o.max_speed_rad_s, "rad/s");
  pr.positive("max_acceleration_rad_s2", o.max_acceleration_rad_s2, "rad/s^2");
  pr.throw_if_any();
}


void check_params(const MotionLimits& limits) {
  Problems pr("MotionLimits.");
  pr.positive("max_speed_rad_s", limits.max_speed_rad_s, "rad/s");
  pr.positive("max_acceleration_rad_s2", limits.max_acceleration_rad_s2, "rad/s^2");
  pr.throw_if_any();
}

}  // namespace detail

// ---------------------------------------------------------------------------------------------------------------
// Checks before a run

using detail::deg;
using detail::kAxisName;
using detail::num;

std::string TrajectoryCheck::message() const {
  if (ok) return "ok";
  const char* ax = (axis == 0 || axis == 1) ? kAxisName[axis] : "?";
  if (quantity == "angle") {
    if (limit_name == "finite") return fmt::format("t = {} s: {} = {} is not a finite angle", num(t_s), ax, num(value));
    return fmt::format("t = {} s: {} = {} deg is beyond the {} limit {} deg (range of motion {} deg, margin {} deg)",
                       num(t_s), ax, deg(value), limit_name, deg(limit),
                       deg(limit + (limit < 0.0 ? -margin : margin)), deg(margin));
  }
  const char* unit = quantity == "speed" ? "deg/s" : "deg/s^2";
  return fmt::format("t = {} s: {} {} = {} {} exceeds the {} {} {}", num(t_s), ax, quantity, deg(value), unit,
                     limit_name, deg(limit), unit);
}

namespace {

/// Calls f(t) every dt from 0 to the trajectory's end (end included); stops when f returns false.
template <typename F>
void sample_times(const Trajectory& tr, double dt, F&& f) {
  const double d = tr.duration_s();
  if (!(dt > 0.0 && std::isfinite(dt)) || !(d / dt <= 1e8))
    throw Error(Problem{"", "sample_dt_s", num(dt), "a step > 0 s giving at most 1e8 samples", 0, "not a usable sampling step"});
  const auto n = static_cast<std::int64_t>(std::floor(d / dt));
  for (std::int64_t k = 0; k <= n; ++k) {
    const double t = std::min(static_cast<double>(k) * dt, d);
    if (!f(t)) return;
  }
  if (static_cast<double>(n) * dt < d) f(d);
}

}  // namespace

namespace {

// The range's check of one sample (q at t): false and `out` filled when an angle is outside [lo, hi] (the range of
// motion minus the margin).
bool angle_ok(const Vec2& q, double t, const Vec2& lo, const Vec2& hi, double margin_rad, TrajectoryCheck* out) {
  static const char* const lo_name[2] = {"eversion", "dorsiflexion"};
  static const char* const hi_name[2] = {"inversion", "plantarflexion"};
  for (int a = 0; a < 2; ++a) {
    if (lo[a] <= q[a] && q[a] <= hi[a]) continue;
    out->ok = false;
    out->quantity = "angle";
    out->t_s = t;
    out->axis = a;
    out->value = q[a];
    out->margin = margin_rad;
    if (!std::isfinite(q[a])) {
      out->limit_name = "finite";
      out->limit = std::numeric_limits<double>::quiet_NaN();
    } else if (q[a] < lo[a]) {
      out->limit_name = lo_name[a];
      out->limit = lo[a];
    } else {
      out->limit_name = hi_name[a];
      out->limit = hi[a];
    }
    return false;
  }
  return true;
}

// The speed's and acceleration's check of one sample: false and `out` filled when either is beyond its limit.
bool motion_ok(const Reference& r, double t, const MotionLimits& limits, TrajectoryCheck* out) {
  for (int a = 0; a < 2; ++a) {
    const bool speed_bad = !(std::abs(r.qd[a]) <= limits.max_speed_rad_s);
    const bool acc_bad = !(std::abs(r.qdd[a]) <= limits.max_acceleration_rad_s2);
    if (!speed_bad && !acc_bad) continue;
    out->ok = false;
    out->t_s = t;
    out->axis = a;
    if (speed_bad) {
      out->quantity = "speed";
      out->limit_name = "max speed";
      out->value = r.qd[a];
      out->limit = limits.max_speed_rad_s;
    } else {
      out->quantity = "acceleration";
      out->limit_name = "max acceleration";
      out->value = r.qdd[a];
      out->limit = limits.max_acceleration_rad_s2;
    }
    return false;
  }
  return true;
}

void check_margin(double margin_rad) {
  if (!(margin_rad >= 0.0 && std::isfinite(margin_rad)))
    throw Error(Problem{"", "margin_rad", num(margin_rad), "a finite margin >= 0 rad", 0, "not a usable margin"});
}

}  // namespace

TrajectoryCheck check_range_of_motion(const Trajectory& trajectory, const model::RangeOfMotion& rom,
                                      double margin_rad, double sample_dt_s) {
  check_margin(margin_rad);
  const Vec2 lo = rom.lower() + Vec2::Constant(margin_rad);
  const Vec2 hi = rom.upper() - Vec2::Constant(margin_rad);
  TrajectoryCheck out;
  sample_times(trajectory, sample_dt_s,
               [&](double t) { return angle_ok(trajectory.evaluate(t).q, t, lo, hi, margin_rad, &out); });
  return out;
}

TrajectoryCheck check_motion_limits(const Trajectory& trajectory, const MotionLimits& limits, double sample_dt_s) {
  detail::check_params(limits);
  TrajectoryCheck out;
  sample_times(trajectory, sample_dt_s, [&](double t) { return motion_ok(trajectory.evaluate(t), t, limits, &out); });
  return out;
}

void require_safe(const Trajectory& trajectory, const model::RangeOfMotion& rom, const TrajectoryLimits& limits) {
  // One walk along the path for both checks (each sample evaluated once), until each has found its first violation:
  // the same findings as check_range_of_motion and check_motion_limits.
  check_margin(limits.rom_margin_rad);
  detail::check_params(limits.motion);
  const Vec2 lo = rom.lower() + Vec2::Constant(limits.rom_margin_rad);
  const Vec2 hi = rom.upper() - Vec2::Constant(limits.rom_margin_rad);
  TrajectoryCheck angle, motion;
  sample_times(trajectory, limits.sample_dt_s, [&](double t) {
    const Reference r = trajectory.evaluate(t);
    if (angle.ok) (void)angle_ok(r.q, t, lo, hi, limits.rom_margin_rad, &angle);
    if (motion.ok) (void)motion_ok(r, t, limits.motion, &motion);
    return angle.ok || motion.ok;
  });
  std::vector<Problem> problems;
  if (!angle.ok)
    problems.push_back({"", "trajectory", "", fmt::format("{} within [{}, {}] deg (range of motion minus margin {} deg)",
                                    angle.axis == 1 ? "phi" : "theta",
                                    deg(rom.lower()[angle.axis == 1 ? 1 : 0] + limits.rom_margin_rad),
                                    deg(rom.upper()[angle.axis == 1 ? 1 : 0] - limits.rom_margin_rad),
                                    deg(limits.rom_margin_rad)), 0, angle.message()});
  if (!motion.ok) {
    const char* unit = motion.quantity == "speed" ? "deg/s" : "deg/s^2";
    problems.push_back({"", "trajectory", "", fmt::format("|{}| <= {} {}", motion.quantity, deg(motion.limit), unit),
                        0, motion.message()});
  }
  if (!problems.empty()) throw Error(std::move(problems));
}

}  // namespace softankle::control

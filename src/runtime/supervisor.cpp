#include "softankle/runtime/supervisor.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <stdexcept>

#include "softankle/control/allocation.hpp"
#include "softankle/core/fastmath.hpp"
#include "softankle/model/kinematics.hpp"
#include "softankle/model/muscle.hpp"
#include "softankle/runtime/supervisor_rules.hpp"

namespace softankle::runtime {

namespace {

constexpr const char* kFaultNames[kFaultCodeCount] = {
    "none",          "estop",          "timing",          "nonfinite-measurement", "nonfinite-reference",
    "nonfinite-command", "comm-watchdog", "loop-overrun", "sensor-spike",          "sensor-stuck",
    "fk-disagreement", "sensor-drift",  "angle-limit",     "velocity-limit",        "reference-limit",
    "pressure-limit", "force-limit",    "supply-low",      "pressure-tracking",     "torque-budget",
    "tracking-error", "command-rate", "record-failure"};

// Positive and finite (NaN fails).
bool positive(double x) noexcept { return x > 0.0 && std::isfinite(x); }

bool non_negative(double x) noexcept { return x >= 0.0 && std::isfinite(x); }

// Bits of the rules that do not block acknowledge(): evaluated in kOk only (they concern the controller's use of
// the platform, not the platform itself).
constexpr std::uint32_t kOkOnlyBits = fault_bit(FaultCode::kTrackingError) | fault_bit(FaultCode::kCommandRate);

}  // namespace

const char* to_string(FaultCode c) noexcept {
  const int i = static_cast<int>(c);
  return (0 <= i && i < kFaultCodeCount) ? kFaultNames[i] : "unknown";
}

bool parse_fault_code(const std::string& name, FaultCode* out) {
  for (int i = 0; i < kFaultCodeCount; ++i) {
    if (name == kFaultNames[i]) {
      *out = static_cast<FaultCode>(i);
      return true;
    }
  }
  return false;
}

const char* to_string(SafetyState s) noexcept {
  switch (s) {
    case SafetyState::kOk: return "ok";
    case SafetyState::kRampDown: return "ramp-down";
    case SafetyState::kVented: return "vented";
  }
  return "unknown";
}

// ---- configuration ----------------------------------------------------------------------------------------------

SupervisorConfig::SupervisorConfig() : SupervisorConfig(model::RobotParams{}, model::RangeOfMotion{}) {}

SupervisorConfig::SupervisorConfig(const model::RobotParams& r, const model::RangeOfMotion& range)
    : robot(r), rom(range) {
  period_s = r.integrator.control_period_s;
  pressure_command_max_pa = std::min(r.muscle.max_pressure_pa, r.valve.muscle_clamp_pa);
  pressure_measured_max_pa = pressure_command_max_pa + 0.3e5;
  force_command_max_n = r.muscle.rated_force_n;
  force_measured_max_n = 1.1 * r.muscle.rated_force_n;
  max_sample_age_s = 3.0 * period_s;
}

const char* validate(const SupervisorConfig& c) noexcept {
  if (!positive(c.period_s) || c.period_s > 0.1) return "period_s must be in (0, 0.1] s";
  const Vec2 lo = c.rom.lower() + Vec2::Constant(c.angle_margin_rad);
  const Vec2 hi = c.rom.upper() - Vec2::Constant(c.angle_margin_rad);
  if (!non_negative(c.angle_margin_rad)) return "angle_margin_rad must be >= 0";
  if (!(lo[0] < hi[0] && lo[1] < hi[1])) return "rom shrunk by angle_margin_rad leaves no range";
  if (!(lo[0] <= 0.0 && 0.0 <= hi[0] && lo[1] <= 0.0 && 0.0 <= hi[1]))
    return "rom shrunk by angle_margin_rad must contain the home pose";
  if (!positive(c.velocity_limit_rad_s)) return "velocity_limit_rad_s must be > 0";
  if (!(1 <= c.velocity_window_cycles && c.velocity_window_cycles <= 64))
    return "velocity_window_cycles must be in [1, 64]";
  if (!positive(c.reference_speed_limit_rad_s)) return "reference_speed_limit_rad_s must be > 0";
  if (!std::isfinite(c.tracking_error_limit_rad)) return "tracking_error_limit_rad must be finite";
  if (!non_negative(c.tracking_error_time_s)) return "tracking_error_time_s must be >= 0";
  if (!positive(c.pressure_command_max_pa)) return "pressure_command_max_pa must be > 0";
  if (!(std::isfinite(c.pressure_measured_max_pa) && c.pressure_measured_max_pa >= c.pressure_command_max_pa))
    return "pressure_measured_max_pa must be >= pressure_command_max_pa";
  if (!(std::isfinite(c.pressure_measured_min_pa) && c.pressure_measured_min_pa <= 0.0))
    return "pressure_measured_min_pa must be <= 0";
  if (!positive(c.force_command_max_n)) return "force_command_max_n must be > 0";
  if (!(std::isfinite(c.force_measured_max_n) && c.force_measured_max_n >= c.force_command_max_n))
    return "force_measured_max_n must be >= force_command_max_n";
  if (!non_negative(c.supply_min_pa)) return "supply_min_pa must be >= 0";
  if (!positive(c.pressure_residual_limit_pa)) return "pressure_residual_limit_pa must be > 0";
  if (!non_negative(c.pressure_residual_time_s)) return "pressure_residual_time_s must be >= 0";
  if (!positive(c.voltage_rate_limit_v_per_s)) return "voltage_rate_limit_v_per_s must be > 0";
  if (!positive(c.rate_clip_fault_time_s)) return "rate_clip_fault_time_s must be > 0";
  if (!positive(c.spike_angle_rad) || !non_negative(c.spike_angle_rate_rad_s)) return "spike_angle_* must be > 0";
  if (!positive(c.spike_actuator_m) || !non_negative(c.spike_actuator_rate_m_s)) return "spike_actuator_* must be > 0";
  if (!positive(c.spike_pressure_pa) || !non_negative(c.spike_pressure_rate_pa_s))
    return "spike_pressure_* must be > 0";
  if (c.stuck_min_cycles < 1) return "stuck_min_cycles must be >= 1";
  if (!positive(c.stuck_angle_witness_rad) || !positive(c.stuck_actuator_witness_m) ||
      !positive(c.stuck_pressure_witness_pa) || !positive(c.stuck_torque_witness_rad))
    return "stuck_*_witness must be > 0";
  if (!positive(c.fk_disagreement_rad) || c.fk_disagreement_cycles < 1) return "fk_disagreement_* must be > 0";
  if (!positive(c.fk_residual_limit_m)) return "fk_residual_limit_m must be > 0";
  if (!positive(c.drift_limit_rad) || !positive(c.drift_time_constant_s)) return "drift_* must be > 0";
  if (c.comm_max_lost_cycles < 0) return "comm_max_lost_cycles must be >= 0";
  if (!std::isfinite(c.max_sample_age_s)) return "max_sample_age_s must be finite";
  if (!(std::isfinite(c.overrun_factor) && c.overrun_factor > 1.0)) return "overrun_factor must be > 1";
  if (c.overrun_cycles < 1) return "overrun_cycles must be >= 1";
  if (!(std::isfinite(c.stall_s) && c.stall_s > c.period_s)) return "stall_s must be > period_s";
  if (!positive(c.interaction_torque_budget_nm) || !non_negative(c.interaction_torque_time_s))
    return "interaction_torque_* must be > 0";
  if (!positive(c.disturbance_budget_nm) || !non_negative(c.disturbance_time_s)) return "disturbance_* must be > 0";
  if (!(positive(c.ramp_down_s) && c.ramp_down_s <= 0.3)) return "ramp_down_s must be in (0, 0.3] s";
  if (c.ack_clean_cycles < 1) return "ack_clean_cycles must be >= 1";
  return "";
}

// ---- the supervisor ---------------------------------------------------------------------------------------------

namespace {
const SupervisorConfig& checked(const SupervisorConfig& c) {
  const char* why = validate(c);
  if (why[0] != '\0') throw std::invalid_argument(std::string("SupervisorConfig: ") + why);
  return c;
}
}  // namespace

Supervisor::Supervisor(const SupervisorConfig& cfg)
    : cfg_(checked(cfg)), home_lengths_(model::home_lengths(cfg_.robot.geometry)) {
  limits_.lo = cfg_.rom.lower() + Vec2::Constant(cfg_.angle_margin_rad);
  limits_.hi = cfg_.rom.upper() - Vec2::Constant(cfg_.angle_margin_rad);
  v_cmd_max_ = model::valve_voltage_from_pressure(cfg_.robot.valve, cfg_.pressure_command_max_pa);
  for (auto& q : window_.q) q.setZero();
  reset(Measurements{});
  initialised_ = false;
}

void Supervisor::reset(const Measurements& first) noexcept {
  initialised_ = true;
  const bool finite = detail::finite_measurement(first);
  last_ = first;
  have_last_ = finite;
  if (finite) {
    window_.restart(first.angles_rad, first.t_s);
  } else {
    window_.restart();
  }
  fk_q_ = first.angles_rad.allFinite() ? first.angles_rad : Vec2::Zero();
  fk_ok_ = false;
  if (first.actuator_m.allFinite()) {
    model::FkOptions opt;
    opt.max_residual_m = cfg_.fk_residual_limit_m;
    opt.initial_guess = fk_q_;
    const model::FkResult fk = model::forward_kinematics(cfg_.robot.geometry, first.actuator_m, opt);
    fk_ok_ = fk.converged;
    if (fk.converged) fk_q_ = fk.q;
  }
  fk_agreement_ = detail::FkAgreement{};
  muscle_ = detail::MuscleState{};
  overrun_count_ = stale_count_ = 0;
  ft_time_ = rate_clip_time_ = 0.0;
  use_ = detail::ControllerUseState{};
  clean_cycles_ = 0;
  last_vent_ = false;
  // The valve model and the held output start at the measured pressures.
  for (int i = 0; i < 3; ++i) {
    const double p = first.pressure_pa[i];
    const double p0 = (std::isfinite(p) && p > 0.0) ? std::min(p, cfg_.pressure_command_max_pa) : 0.0;
    p_model_[i] = p0;
    delay_[i].reset(p0);
    last_out_[i] = p0 > 0.0 ? std::min(model::valve_voltage_from_pressure(cfg_.robot.valve, p0), v_cmd_max_) : 0.0;
  }
  // Stuck detection starts from the first values and witnesses.
  double values[detail::kStuckChannels], witness[detail::kStuckChannels];
  detail::stuck_channels(first, fk_q_, p_model_, values, witness);
  detail::restart_stuck(values, witness, fk_q_, &stuck_);
}

detail::RuleSink Supervisor::sink(detail::Trip* first) noexcept {
  return detail::RuleSink(first, &report_.active, peak_ratio_);
}

double Supervisor::peak_ratio(FaultCode c) const noexcept {
  const int i = static_cast<int>(c);
  return (0 <= i && i < kFaultCodeCount) ? peak_ratio_[i] : 0.0;
}

void Supervisor::clear_peaks() noexcept {
  for (double& p : peak_ratio_) p = 0.0;
}

void Supervisor::update_valve_model(const Vec3& voltage, bool vent, double dt) noexcept {
  const model::ValveParams& v = cfg_.robot.valve;
  for (int i = 0; i < 3; ++i) {
    const auto iu = static_cast<std::size_t>(i);
    const double pc = vent ? 0.0 : model::valve_pressure_from_voltage(v, voltage[i]);
    delay_[iu].push(std::isfinite(pc) ? pc : 0.0);
    const double delayed = delay_[iu].delayed(model::valve_dead_time(v, p_model_[i]) / cfg_.period_s);
    const double target = model::valve_target_pressure(v, delayed, v.supply_pressure_pa);
    const double tau = model::valve_time_constant(v, p_model_[i]);
    const double a = tau > 0.0 ? exp_inline(-dt / tau) : 0.0;
    p_model_[i] = target + (p_model_[i] - target) * a;
  }
}

void Supervisor::evaluate_measurement(const Measurements& m, detail::RuleSink& sink) noexcept {
  const model::RobotParams& rp = cfg_.robot;
  double elapsed = have_last_ ? m.t_s - last_.t_s : cfg_.period_s;
  if (!(elapsed > 0.0)) elapsed = cfg_.period_s;
  elapsed = std::min(elapsed, 0.1);

  // Forward kinematics of the displacement transducers, warm-started from the last solution.
  model::FkOptions opt;
  opt.max_residual_m = cfg_.fk_residual_limit_m;
  // Stop after a step that moved the wires by less than 0.1 mm. The transducers' noise (0.02 mm) moves the answer by
  // about that much from one cycle to the next, so a tighter tolerance (it was 10 nm) costs a second iteration in
  // every cycle; with this one, 99.5 % of the cycles of the paper's sine take one. The step left undone is of order
  // the last step squared: 2.6e-7 rad at most over 20 s of noisy motion, far below the rules' limits (a degree and
  // more; Supervisor.TheTransducersPoseIsWithinItsTolerance).
  opt.tolerance_m = 1e-4;
  opt.initial_guess = fk_ok_ ? fk_q_ : m.angles_rad;
  const model::FkResult fk = model::forward_kinematics(rp.geometry, home_lengths_, m.actuator_m, opt);
  fk_ok_ = fk.converged;
  if (fk_ok_) fk_q_ = fk.q;

  if (have_last_) detail::spike_rules(cfg_, m, last_, elapsed, sink);
  {
    double values[detail::kStuckChannels], witness[detail::kStuckChannels];
    detail::stuck_channels(m, fk_q_, p_model_, values, witness);
    detail::stuck_rules(cfg_, values, witness, m.angles_rad, home_lengths_, fk_ok_, &stuck_, sink);
  }
  detail::fk_rules(cfg_, fk, m.angles_rad, elapsed, &fk_agreement_, sink);
  detail::angle_rules(limits_, m.angles_rad, fk_ok_, fk_q_, sink);
  detail::velocity_rules(cfg_, m.angles_rad, m.t_s, &window_, sink);
  detail::muscle_rules(cfg_, m, law_, p_model_, elapsed, &muscle_, sink);
  detail::interaction_torque_rules(cfg_, m.torque_nm, elapsed, &ft_time_, sink);
}

void Supervisor::evaluate(const SupervisorInput& in, double dt, bool fresh, detail::RuleSink& sink) noexcept {
  const detail::InputValidity valid = detail::input_rules(in, sink);
  detail::comm_rules(cfg_, fresh, stale_count_, in.lost_cycles, sink);
  detail::overrun_rules(cfg_, in.dt_s, &overrun_count_, sink);
  if (valid.reference_finite) detail::reference_rules(cfg_, limits_, in.ref, sink);
  if (fresh && valid.measurement_finite) evaluate_measurement(in.meas, sink);
  // Rules about the controller's use of the platform: only while its output is passed.
  if (state_ == SafetyState::kOk) {
    detail::controller_use_rules(cfg_, in, dt, fresh, valid, &use_, sink);
  } else {
    use_ = detail::ControllerUseState{};
  }
}

Vec3 Supervisor::output_from_controller(const SupervisorInput& in, double dt, std::uint32_t* clipped,
                                        detail::RuleSink& sink) noexcept {
  const model::RobotParams& rp = cfg_.robot;
  Vec3 v = in.ctrl.command.voltage_v;
  const double max_step = cfg_.voltage_rate_limit_v_per_s * std::min(dt, cfg_.overrun_factor * cfg_.period_s);
  for (int i = 0; i < 3; ++i) {
    // 1. rate limit from the last voltage sent
    const double d = v[i] - last_out_[i];
    sink.note(FaultCode::kCommandRate, max_step > 0.0 ? std::abs(d) / max_step : 0.0);
    if (d > max_step) {
      v[i] = last_out_[i] + max_step;
      *clipped |= kClipRate;
    } else if (d < -max_step) {
      v[i] = last_out_[i] - max_step;
      *clipped |= kClipRate;
    }
    // 2. pressure limit, then the force limit at the measured contraction
    double cap = v_cmd_max_;
    const double s = rp.muscle_force_scale[static_cast<std::size_t>(i)];
    const double p_f = detail::law_pressure(law_, i, cfg_.force_command_max_n / (s > 0.0 ? s : 1.0));
    bool force_cap = false;
    if (std::isfinite(p_f) && p_f < cfg_.pressure_command_max_pa) {
      const double vf = p_f > 0.0 ? model::valve_voltage_from_pressure(rp.valve, p_f) : 0.0;
      if (vf < cap) {
        cap = vf;
        force_cap = true;
      }
    }
    if (v[i] > cap) {
      v[i] = cap;
      *clipped |= force_cap ? kClipForce : kClipPressure;
    }
    if (!(v[i] >= rp.valve.voltage_min_v)) {
      v[i] = rp.valve.voltage_min_v;
      *clipped |= kClipPressure;
    }
  }
  return v;
}

ValveCommand Supervisor::check(const SupervisorInput& in, SupervisorReport* report) noexcept {
  if (!initialised_) reset(in.meas);
  ++cycle_;
  report_.cycle = cycle_;
  report_.active = 0;
  report_.clipped = kClipNone;
  report_.held = false;

  const double dt_valid = positive(in.dt_s) ? in.dt_s : cfg_.period_s;
  const double dt = std::min(dt_valid, cfg_.stall_s);

  // The valve model advances over the period that just ended, with the command that was sent for it.
  update_valve_model(last_out_, last_vent_, dt);

  // Is this frame new, in order and on time?
  const Measurements& m = in.meas;
  bool fresh = in.comm_ok;
  if (fresh && have_last_) {
    const bool newer = (m.sequence > last_.sequence && !(m.t_s < last_.t_s)) ||
                       (m.sequence == last_.sequence && m.t_s > last_.t_s);
    if (!newer) fresh = false;
  }
  if (fresh && cfg_.max_sample_age_s > 0.0 && !(in.t_s - m.t_s <= cfg_.max_sample_age_s)) fresh = false;
  stale_count_ = fresh ? 0 : stale_count_ + 1;
  report_.fresh = fresh;

  // The nominal muscle law at the measured contractions, for the force rule and the output's force cap.
  law_ = detail::measured_muscle_law(cfg_.robot.muscle, m.actuator_m);
  detail::Trip first;
  detail::RuleSink rules = sink(&first);
  evaluate(in, dt, fresh, rules);
  if (fresh && detail::finite_measurement(m)) {
    last_ = m;
    have_last_ = true;
  }

  ValveCommand out;
  if (state_ == SafetyState::kOk && first.code == FaultCode::kNone) {
    if (!fresh) {
      out.voltage_v = last_out_;
      out.vent = last_vent_;
      report_.held = true;
    } else if (in.ctrl.command.vent) {
      out.voltage_v.setZero();
      out.vent = true;
    } else {
      std::uint32_t clipped = kClipNone;
      out.voltage_v = output_from_controller(in, dt, &clipped, rules);
      report_.clipped = clipped;
      detail::command_rate_rules(cfg_, (clipped & kClipRate) != 0u, dt, in.ctrl.command.voltage_v, last_out_,
                                 &rate_clip_time_, rules);
    }
  }

  if (state_ == SafetyState::kOk && first.code != FaultCode::kNone) {
    // Latch: ramp from the last voltages that were sent (the last safe ones).
    state_ = SafetyState::kRampDown;
    fault_ = first.code;
    latched_ = first;
    ramp_from_ = last_vent_ ? Vec3(Vec3::Zero()) : last_out_;
    ramp_elapsed_s_ = 0.0;
    fault_t_s_ = in.t_s;
    report_.detect_t_s = in.t_s;
    report_.detect_cycle = cycle_;
    if (first.signal != nullptr && first.signal[0] != '\0') {
      std::snprintf(text_, sizeof text_, "%s %s=%.6g limit=%.6g", to_string(first.code), first.signal, first.value,
                    first.limit);
    } else {
      std::snprintf(text_, sizeof text_, "%s", to_string(first.code));
    }
  }

  if (state_ == SafetyState::kRampDown) {
    ramp_elapsed_s_ += std::max(dt_valid, cfg_.period_s);
    const double since = in.t_s - fault_t_s_ + cfg_.period_s;
    if (std::isfinite(since) && since > ramp_elapsed_s_) ramp_elapsed_s_ = since;
    const double frac = 1.0 - ramp_elapsed_s_ / cfg_.ramp_down_s;
    if (frac > 1e-6) {  // within 1 us of the end: vent (no extra period for rounding)
      out.voltage_v = frac * ramp_from_;
      out.vent = false;
      report_.ramp_fraction = frac;
    } else {
      state_ = SafetyState::kVented;
    }
  }
  if (state_ == SafetyState::kVented) {
    out.voltage_v.setZero();
    out.vent = true;
    report_.ramp_fraction = 0.0;
  } else if (state_ == SafetyState::kOk) {
    report_.ramp_fraction = 1.0;
  }

  // The output itself is checked last: never a non-finite voltage, never outside [0, the command limit].
  for (int i = 0; i < 3; ++i) {
    const double v = out.voltage_v[i];
    if (!(cfg_.robot.valve.voltage_min_v <= v && v <= v_cmd_max_)) {
      out.voltage_v.setZero();
      out.vent = true;
      break;
    }
  }
  last_out_ = out.voltage_v;
  last_vent_ = out.vent;

  // acknowledge() needs every rule quiet (those that only concern the controller's use excepted).
  if ((report_.active & ~kOkOnlyBits) == 0u) {
    if (clean_cycles_ < 0xffffffffu) ++clean_cycles_;
  } else {
    clean_cycles_ = 0;
  }

  report_.state = state_;
  report_.fault = fault_;
  report_.rule = to_string(fault_);
  report_.signal = latched_.signal;
  report_.value = latched_.value;
  report_.limit = latched_.limit;
  report_.clean_cycles = clean_cycles_;
  if (state_ == SafetyState::kOk) {
    report_.detect_t_s = 0.0;
    report_.detect_cycle = 0;
  }
  if (report != nullptr) *report = report_;
  return out;
}

bool Supervisor::acknowledge() noexcept {
  if (state_ == SafetyState::kOk) return true;
  if (state_ != SafetyState::kVented) return false;
  if (clean_cycles_ < static_cast<std::uint32_t>(cfg_.ack_clean_cycles)) return false;
  state_ = SafetyState::kOk;
  fault_ = FaultCode::kNone;
  latched_ = detail::Trip{};
  text_[0] = '\0';
  reset(last_);
  // The valves were vented: the output restarts from 0 V (and rises at the rate limit).
  last_out_.setZero();
  last_vent_ = true;
  report_ = SupervisorReport{};
  return true;
}

}  // namespace softankle::runtime

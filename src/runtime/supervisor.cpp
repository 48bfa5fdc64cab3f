#include "softankle/runtime/supervisor.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <stdexcept>

#include "softankle/control/allocation.hpp"
#include "softankle/model/kinematics.hpp"
#include "softankle/model/muscle.hpp"

namespace softankle::runtime {

namespace {

constexpr const char* kFaultNames[kFaultCodeCount] = {
    "none",          "estop",          "timing",          "nonfinite-measurement", "nonfinite-reference",
    "nonfinite-command", "comm-watchdog", "loop-overrun", "sensor-spike",          "sensor-stuck",
    "fk-disagreement", "sensor-drift",  "angle-limit",     "velocity-limit",        "reference-limit",
    "pressure-limit", "force-limit",    "supply-low",      "pressure-tracking",     "torque-budget",
    "tracking-error", "command-rate", "record-failure"};

constexpr const char* kAxisName[2] = {"theta", "phi"};
constexpr const char* kAxisFkName[2] = {"theta_fk", "phi_fk"};
constexpr const char* kAxisVsFk[2] = {"theta_vs_fk", "phi_vs_fk"};
constexpr const char* kAxisDrift[2] = {"theta_drift", "phi_drift"};
constexpr const char* kAxisRate[2] = {"theta_rate", "phi_rate"};
constexpr const char* kAxisRef[2] = {"theta_ref", "phi_ref"};
constexpr const char* kAxisRefRate[2] = {"theta_ref_rate", "phi_ref_rate"};
constexpr const char* kAxisError[2] = {"theta_error", "phi_error"};
constexpr const char* kAxisTauD[2] = {"tau_d_hat_theta", "tau_d_hat_phi"};
constexpr const char* kTorqueName[2] = {"torque_x", "torque_y"};
constexpr const char* kActuatorName[3] = {"actuator1", "actuator2", "actuator3"};
constexpr const char* kPressureName[3] = {"pressure1", "pressure2", "pressure3"};
constexpr const char* kForceName[3] = {"force1", "force2", "force3"};
constexpr const char* kVoltageName[3] = {"voltage1", "voltage2", "voltage3"};
constexpr const char* kStuckName[10] = {"theta",     "phi",       "actuator1", "actuator2", "actuator3",
                                        "pressure1", "pressure2", "pressure3", "torque_x",  "torque_y"};

bool finite_measurement(const Measurements& m) noexcept {
  return std::isfinite(m.t_s) && m.angles_rad.allFinite() && m.actuator_m.allFinite() &&
         m.pressure_pa.allFinite() && m.force_n.allFinite() && m.torque_nm.allFinite() && std::isfinite(m.supply_pa);
}

bool finite_command(const control::ControlOutput& c) noexcept {
  return c.command.voltage_v.allFinite() && c.tau.allFinite() && c.tau_d_hat.allFinite() && c.force_n.allFinite() &&
         c.pressure_cmd_pa.allFinite();
}

// Positive and finite (NaN fails).
bool positive(double x) noexcept { return x > 0.0 && std::isfinite(x); }

constexpr double kHuge = 1e300;  // a ratio for "beyond any limit" (a finite stand-in for infinity)

// value / limit for a negative lower limit (both negative): 1 at the limit.
double ratio_below(double value, double limit) noexcept { return limit < 0.0 ? value / limit : kHuge; }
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
  q_lo_ = cfg_.rom.lower() + Vec2::Constant(cfg_.angle_margin_rad);
  q_hi_ = cfg_.rom.upper() - Vec2::Constant(cfg_.angle_margin_rad);
  v_cmd_max_ = model::valve_voltage_from_pressure(cfg_.robot.valve, cfg_.pressure_command_max_pa);
  for (auto& q : q_ring_) q.setZero();
  reset(Measurements{});
  initialised_ = false;
}

void Supervisor::reset(const Measurements& first) noexcept {
  initialised_ = true;
  const bool finite = finite_measurement(first);
  last_ = first;
  have_last_ = finite;
  ring_head_ = 0;
  ring_count_ = 0;
  if (finite) {
    q_ring_[0] = first.angles_rad;
    t_ring_[0] = first.t_s;
    ring_count_ = 1;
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
  fk_bad_count_ = 0;
  drift_.setZero();
  pressure_count_ = force_count_ = supply_count_ = overrun_count_ = stale_count_ = 0;
  for (double& r : residual_time_) r = 0.0;
  ft_time_ = td_time_ = tracking_time_ = rate_clip_time_ = 0.0;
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
  const Vec3 x_ik = home_lengths_ - model::wire_lengths(cfg_.robot.geometry, fk_q_);
  const double values[kStuckChannels] = {first.angles_rad[0],  first.angles_rad[1],  first.actuator_m[0],
                                         first.actuator_m[1],  first.actuator_m[2],  first.pressure_pa[0],
                                         first.pressure_pa[1], first.pressure_pa[2], first.torque_nm[0],
                                         first.torque_nm[1]};
  const double witness[kStuckChannels] = {fk_q_[0],      fk_q_[1],      x_ik[0],       x_ik[1],
                                          x_ik[2],       p_model_[0],   p_model_[1],   p_model_[2],
                                          first.angles_rad[0], first.angles_rad[1]};
  for (int c = 0; c < kStuckChannels; ++c) {
    stuck_value_[c] = values[c];
    stuck_witness_[c] = witness[c];
    stuck_count_[c] = 0;
  }
}

void Supervisor::note(FaultCode code, double ratio) noexcept {
  double& p = peak_ratio_[static_cast<int>(code)];
  if (!(ratio <= p)) p = std::isfinite(ratio) ? ratio : kHuge;
}

double Supervisor::peak_ratio(FaultCode c) const noexcept {
  const int i = static_cast<int>(c);
  return (0 <= i && i < kFaultCodeCount) ? peak_ratio_[i] : 0.0;
}

void Supervisor::clear_peaks() noexcept {
  for (double& p : peak_ratio_) p = 0.0;
}

void Supervisor::raise(Trip* first, FaultCode code, const char* signal, double value, double limit) noexcept {
  report_.active |= fault_bit(code);
  if (first->code == FaultCode::kNone) *first = Trip{code, signal, value, limit};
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
    const double a = tau > 0.0 ? std::exp(-dt / tau) : 0.0;
    p_model_[i] = target + (p_model_[i] - target) * a;
  }
}

void Supervisor::evaluate_measurement(const Measurements& m, Trip* first) noexcept {
  const model::RobotParams& rp = cfg_.robot;
  double elapsed = have_last_ ? m.t_s - last_.t_s : cfg_.period_s;
  if (!(elapsed > 0.0)) elapsed = cfg_.period_s;
  elapsed = std::min(elapsed, 0.1);

  // Forward kinematics of the displacement transducers, warm-started from the last solution.
  model::FkOptions opt;
  opt.max_residual_m = cfg_.fk_residual_limit_m;
  opt.tolerance_m = 1e-8;  // 10 nm of wire, 1e-7 rad: far below the rules' limits (a degree and more)
  opt.initial_guess = fk_ok_ ? fk_q_ : m.angles_rad;
  const model::FkResult fk = model::forward_kinematics(rp.geometry, home_lengths_, m.actuator_m, opt);
  fk_ok_ = fk.converged;
  if (fk_ok_) fk_q_ = fk.q;

  // Spikes: a jump between fresh samples larger than noise + the fastest physical motion.
  if (have_last_) {
    for (int i = 0; i < 2; ++i) {
      const double jump = std::abs(m.angles_rad[i] - last_.angles_rad[i]);
      const double lim = cfg_.spike_angle_rad + cfg_.spike_angle_rate_rad_s * elapsed;
      note(FaultCode::kSensorSpike, jump / lim);
      if (jump > lim) raise(first, FaultCode::kSensorSpike, kAxisName[i], jump, lim);
    }
    for (int i = 0; i < 3; ++i) {
      const double jump = std::abs(m.actuator_m[i] - last_.actuator_m[i]);
      const double lim = cfg_.spike_actuator_m + cfg_.spike_actuator_rate_m_s * elapsed;
      note(FaultCode::kSensorSpike, jump / lim);
      if (jump > lim) raise(first, FaultCode::kSensorSpike, kActuatorName[i], jump, lim);
    }
    for (int i = 0; i < 3 && cfg_.pressure_monitors; ++i) {
      const double jump = std::abs(m.pressure_pa[i] - last_.pressure_pa[i]);
      const double lim = cfg_.spike_pressure_pa + cfg_.spike_pressure_rate_pa_s * elapsed;
      note(FaultCode::kSensorSpike, jump / lim);
      if (jump > lim) raise(first, FaultCode::kSensorSpike, kPressureName[i], jump, lim);
    }
  }

  // Stuck: bit-identical while an independent witness moved (robust to quantisation: a still platform whose
  // readings sit on one code does not move its witness either).
  {
    const Vec3 x_ik = home_lengths_ - model::wire_lengths(rp.geometry, m.angles_rad);
    const double values[kStuckChannels] = {m.angles_rad[0],  m.angles_rad[1],  m.actuator_m[0], m.actuator_m[1],
                                           m.actuator_m[2],  m.pressure_pa[0], m.pressure_pa[1], m.pressure_pa[2],
                                           m.torque_nm[0],   m.torque_nm[1]};
    const double witness[kStuckChannels] = {fk_q_[0], fk_q_[1],      x_ik[0],       x_ik[1],         x_ik[2],
                                            p_model_[0], p_model_[1], p_model_[2], m.angles_rad[0], m.angles_rad[1]};
    const double threshold[kStuckChannels] = {
        cfg_.stuck_angle_witness_rad,    cfg_.stuck_angle_witness_rad,    cfg_.stuck_actuator_witness_m,
        cfg_.stuck_actuator_witness_m,   cfg_.stuck_actuator_witness_m,   cfg_.stuck_pressure_witness_pa,
        cfg_.stuck_pressure_witness_pa,  cfg_.stuck_pressure_witness_pa,  cfg_.stuck_torque_witness_rad,
        cfg_.stuck_torque_witness_rad};
    for (int c = 0; c < kStuckChannels; ++c) {
      const bool witness_valid = (c >= 2) || fk_ok_;
      if (c >= 8 && !(cfg_.check_ft_stuck && cfg_.ft_sensor)) continue;
      if (c >= 5 && c < 8 && !cfg_.pressure_monitors) continue;
      if (values[c] != stuck_value_[c]) {
        stuck_value_[c] = values[c];
        stuck_count_[c] = 0;
        if (witness_valid) stuck_witness_[c] = witness[c];
        continue;
      }
      if (stuck_count_[c] < cfg_.stuck_min_cycles) ++stuck_count_[c];
      if (!witness_valid) continue;
      const double moved = std::abs(witness[c] - stuck_witness_[c]);
      if (stuck_count_[c] >= cfg_.stuck_min_cycles) note(FaultCode::kSensorStuck, moved / threshold[c]);
      if (stuck_count_[c] >= cfg_.stuck_min_cycles && moved > threshold[c])
        raise(first, FaultCode::kSensorStuck, kStuckName[c], moved, threshold[c]);
    }
  }

  // Goniometers vs FK: a large disagreement (or FK failing) for several samples, and a slow drift.
  {
    bool bad = !fk_ok_;
    const char* sig = "fk_residual";
    double val = fk.residual_m, lim = cfg_.fk_residual_limit_m;
    Vec2 r = Vec2::Zero();
    note(FaultCode::kFkDisagreement, fk.residual_m / cfg_.fk_residual_limit_m);
    if (fk_ok_) {
      r = m.angles_rad - fk.q;
      note(FaultCode::kFkDisagreement, r.cwiseAbs().maxCoeff() / cfg_.fk_disagreement_rad);
      for (int i = 0; i < 2; ++i) {
        if (std::abs(r[i]) > cfg_.fk_disagreement_rad) {
          bad = true;
          sig = kAxisVsFk[i];
          val = r[i];
          lim = cfg_.fk_disagreement_rad;
        }
      }
      const double a = 1.0 - std::exp(-elapsed / cfg_.drift_time_constant_s);
      drift_ += a * (r - drift_);
      note(FaultCode::kSensorDrift, drift_.cwiseAbs().maxCoeff() / cfg_.drift_limit_rad);
      for (int i = 0; i < 2; ++i) {
        if (std::abs(drift_[i]) > cfg_.drift_limit_rad)
          raise(first, FaultCode::kSensorDrift, kAxisDrift[i], drift_[i], cfg_.drift_limit_rad);
      }
    }
    fk_bad_count_ = bad ? fk_bad_count_ + 1 : 0;
    if (bad) report_.active |= fault_bit(FaultCode::kFkDisagreement);
    if (fk_bad_count_ >= cfg_.fk_disagreement_cycles) raise(first, FaultCode::kFkDisagreement, sig, val, lim);
  }

  // Angles: goniometers, and FK as a second opinion.
  for (int i = 0; i < 2; ++i) {
    const double q = m.angles_rad[i];
    const double mid = 0.5 * (q_lo_[i] + q_hi_[i]), half = 0.5 * (q_hi_[i] - q_lo_[i]);
    note(FaultCode::kAngleLimit, std::abs(q - mid) / half);
    if (fk_ok_) note(FaultCode::kAngleLimit, std::abs(fk_q_[i] - mid) / half);
    if (!(q_lo_[i] <= q)) raise(first, FaultCode::kAngleLimit, kAxisName[i], q, q_lo_[i]);
    if (!(q <= q_hi_[i])) raise(first, FaultCode::kAngleLimit, kAxisName[i], q, q_hi_[i]);
    if (fk_ok_) {
      const double qf = fk_q_[i];
      if (!(q_lo_[i] <= qf)) raise(first, FaultCode::kAngleLimit, kAxisFkName[i], qf, q_lo_[i]);
      if (!(qf <= q_hi_[i])) raise(first, FaultCode::kAngleLimit, kAxisFkName[i], qf, q_hi_[i]);
    }
  }

  // Speed from successive fresh angles over a window.
  ring_head_ = (ring_head_ + 1) % (kMaxWindow + 1);
  q_ring_[ring_head_] = m.angles_rad;
  t_ring_[ring_head_] = m.t_s;
  ring_count_ = std::min(ring_count_ + 1, kMaxWindow + 1);
  const int n = cfg_.velocity_window_cycles;
  if (ring_count_ > n) {
    const int tail = (ring_head_ - n + (kMaxWindow + 1)) % (kMaxWindow + 1);
    const double span = t_ring_[ring_head_] - t_ring_[tail];
    if (span > 0.0) {
      const Vec2 v = (q_ring_[ring_head_] - q_ring_[tail]) / span;
      note(FaultCode::kVelocityLimit, v.cwiseAbs().maxCoeff() / cfg_.velocity_limit_rad_s);
      for (int i = 0; i < 2; ++i) {
        if (!(std::abs(v[i]) <= cfg_.velocity_limit_rad_s))
          raise(first, FaultCode::kVelocityLimit, kAxisRate[i], v[i], cfg_.velocity_limit_rad_s);
      }
    }
  }

  // Pressures (plausible range), forces (nominal model at the measured contraction), supply.
  if (cfg_.pressure_monitors) {
    int worst = -1;
    for (int i = 0; i < 3; ++i) {
      const double p = m.pressure_pa[i];
      note(FaultCode::kPressureLimit,
           p >= 0.0 ? p / cfg_.pressure_measured_max_pa : ratio_below(p, cfg_.pressure_measured_min_pa));
      if (!(cfg_.pressure_measured_min_pa <= p && p <= cfg_.pressure_measured_max_pa)) worst = i;
    }
    pressure_count_ = worst >= 0 ? pressure_count_ + 1 : 0;
    if (worst >= 0) {
      const double p = m.pressure_pa[worst];
      const double lim =
          p > cfg_.pressure_measured_max_pa ? cfg_.pressure_measured_max_pa : cfg_.pressure_measured_min_pa;
      report_.active |= fault_bit(FaultCode::kPressureLimit);
      if (pressure_count_ >= cfg_.pressure_limit_cycles)
        raise(first, FaultCode::kPressureLimit, kPressureName[worst], p, lim);
    }
  }
  if (cfg_.pressure_monitors) {
    const Vec3 kappa = control::measured_contraction(rp.muscle, m.actuator_m);
    int worst = -1;
    double worst_f = 0.0;
    for (int i = 0; i < 3; ++i) {
      const double f = model::muscle_force(rp.muscle, m.pressure_pa[i], kappa[i]) *
                       rp.muscle_force_scale[static_cast<std::size_t>(i)];
      note(FaultCode::kForceLimit, f / cfg_.force_measured_max_n);
      if (!(f <= cfg_.force_measured_max_n) && (worst < 0 || f > worst_f)) {
        worst = i;
        worst_f = f;
      }
    }
    force_count_ = worst >= 0 ? force_count_ + 1 : 0;
    if (worst >= 0) {
      report_.active |= fault_bit(FaultCode::kForceLimit);
      if (force_count_ >= cfg_.force_limit_cycles)
        raise(first, FaultCode::kForceLimit, kForceName[worst], worst_f, cfg_.force_measured_max_n);
    }
  }
  {
    const bool low = !(m.supply_pa >= cfg_.supply_min_pa);
    note(FaultCode::kSupplyLow,
         m.supply_pa > 0.0 ? cfg_.supply_min_pa / m.supply_pa : (cfg_.supply_min_pa > 0.0 ? kHuge : 0.0));
    supply_count_ = low ? supply_count_ + 1 : 0;
    if (low) {
      report_.active |= fault_bit(FaultCode::kSupplyLow);
      if (supply_count_ >= cfg_.supply_low_cycles)
        raise(first, FaultCode::kSupplyLow, "supply", m.supply_pa, cfg_.supply_min_pa);
    }
  }
  // Pressure tracking: the measured pressures against a nominal valve model of the commands that went out.
  for (int i = 0; i < 3 && cfg_.pressure_monitors; ++i) {
    const double r = m.pressure_pa[i] - p_model_[i];
    note(FaultCode::kPressureTracking, std::abs(r) / cfg_.pressure_residual_limit_pa);
    if (std::abs(r) > cfg_.pressure_residual_limit_pa) {
      residual_time_[i] += elapsed;
      report_.active |= fault_bit(FaultCode::kPressureTracking);
      if (residual_time_[i] >= cfg_.pressure_residual_time_s)
        raise(first, FaultCode::kPressureTracking, kPressureName[i], r, cfg_.pressure_residual_limit_pa);
    } else {
      residual_time_[i] = 0.0;
    }
  }
  // Interaction torque measured by the force/torque sensor (joint axes x, y).
  if (cfg_.ft_sensor) {
    const int i = std::abs(m.torque_nm[0]) >= std::abs(m.torque_nm[1]) ? 0 : 1;
    const double tq = m.torque_nm[i];
    note(FaultCode::kTorqueBudget, std::abs(tq) / cfg_.interaction_torque_budget_nm);
    if (std::abs(tq) > cfg_.interaction_torque_budget_nm) {
      ft_time_ += elapsed;
      report_.active |= fault_bit(FaultCode::kTorqueBudget);
      if (ft_time_ >= cfg_.interaction_torque_time_s)
        raise(first, FaultCode::kTorqueBudget, kTorqueName[i], tq, cfg_.interaction_torque_budget_nm);
    } else {
      ft_time_ = 0.0;
    }
  }
}

void Supervisor::evaluate(const SupervisorInput& in, double dt, bool fresh, Trip* first) noexcept {
  const Measurements& m = in.meas;
  if (in.estop) raise(first, FaultCode::kEstop, "estop", 1.0, 0.0);
  if (!std::isfinite(in.t_s)) raise(first, FaultCode::kTiming, "t_s", in.t_s, 0.0);
  if (!positive(in.dt_s)) raise(first, FaultCode::kTiming, "dt_s", in.dt_s, 0.0);

  const bool meas_finite = finite_measurement(m);
  if (!meas_finite) raise(first, FaultCode::kNonFiniteMeasurement, "measurement", 0.0, 0.0);
  const bool ref_finite = in.ref.q.allFinite() && in.ref.qd.allFinite() && in.ref.qdd.allFinite();
  if (!ref_finite) raise(first, FaultCode::kNonFiniteReference, "reference", 0.0, 0.0);
  if (!finite_command(in.ctrl)) raise(first, FaultCode::kNonFiniteCommand, "controller_output", 0.0, 0.0);
  if (!in.record_ok) {
    report_.active |= fault_bit(FaultCode::kRecordFailure);
    raise(first, FaultCode::kRecordFailure, "record", 0.0, 0.0);
  }

  // Communication: frames lost, stale, late or out of order.
  if (!fresh) report_.active |= fault_bit(FaultCode::kCommWatchdog);
  const auto limit_lost = static_cast<std::uint32_t>(cfg_.comm_max_lost_cycles);
  note(FaultCode::kCommWatchdog, cfg_.comm_max_lost_cycles > 0
                                     ? std::max<double>(stale_count_, in.lost_cycles) / cfg_.comm_max_lost_cycles
                                     : (stale_count_ > 0 || in.lost_cycles > 0 ? kHuge : 0.0));
  if (stale_count_ > cfg_.comm_max_lost_cycles)
    raise(first, FaultCode::kCommWatchdog, "stale_frames", stale_count_, cfg_.comm_max_lost_cycles);
  else if (in.lost_cycles > limit_lost)
    raise(first, FaultCode::kCommWatchdog, "lost_cycles", in.lost_cycles, cfg_.comm_max_lost_cycles);

  // Loop timing: one stall, or gross overruns in a row.
  if (positive(in.dt_s)) {
    if (in.dt_s >= cfg_.stall_s) raise(first, FaultCode::kLoopOverrun, "dt_s", in.dt_s, cfg_.stall_s);
    const double gross = cfg_.overrun_factor * cfg_.period_s;
    note(FaultCode::kLoopOverrun, in.dt_s / gross);
    overrun_count_ = in.dt_s > gross ? overrun_count_ + 1 : 0;
    if (overrun_count_ > 0) report_.active |= fault_bit(FaultCode::kLoopOverrun);
    if (overrun_count_ >= cfg_.overrun_cycles) raise(first, FaultCode::kLoopOverrun, "dt_s", in.dt_s, gross);
  }

  // The reference itself: inside the angle limits, not too fast.
  if (ref_finite) {
    for (int i = 0; i < 2; ++i) {
      const double q = in.ref.q[i];
      const double mid = 0.5 * (q_lo_[i] + q_hi_[i]), half = 0.5 * (q_hi_[i] - q_lo_[i]);
      note(FaultCode::kReferenceLimit, std::max(std::abs(q - mid) / half,
                                                std::abs(in.ref.qd[i]) / cfg_.reference_speed_limit_rad_s));
      if (!(q_lo_[i] <= q)) raise(first, FaultCode::kReferenceLimit, kAxisRef[i], q, q_lo_[i]);
      if (!(q <= q_hi_[i])) raise(first, FaultCode::kReferenceLimit, kAxisRef[i], q, q_hi_[i]);
      if (!(std::abs(in.ref.qd[i]) <= cfg_.reference_speed_limit_rad_s))
        raise(first, FaultCode::kReferenceLimit, kAxisRefRate[i], in.ref.qd[i], cfg_.reference_speed_limit_rad_s);
    }
  }

  if (fresh && meas_finite) evaluate_measurement(m, first);

  // Rules about the controller's use of the platform: only while its output is passed.
  if (state_ == SafetyState::kOk) {
    const Vec2& td = in.ctrl.tau_d_hat;
    const int i = std::abs(td[0]) >= std::abs(td[1]) ? 0 : 1;
    note(FaultCode::kTorqueBudget, std::abs(td[i]) / cfg_.disturbance_budget_nm);
    if (std::abs(td[i]) > cfg_.disturbance_budget_nm) {
      td_time_ += dt;
      report_.active |= fault_bit(FaultCode::kTorqueBudget);
      if (td_time_ >= cfg_.disturbance_time_s)
        raise(first, FaultCode::kTorqueBudget, kAxisTauD[i], td[i], cfg_.disturbance_budget_nm);
    } else {
      td_time_ = 0.0;
    }
    if (cfg_.tracking_error_limit_rad > 0.0 && fresh && meas_finite && ref_finite) {
      const Vec2 e = m.angles_rad - in.ref.q;
      const int j = std::abs(e[0]) >= std::abs(e[1]) ? 0 : 1;
      note(FaultCode::kTrackingError, std::abs(e[j]) / cfg_.tracking_error_limit_rad);
      if (std::abs(e[j]) > cfg_.tracking_error_limit_rad) {
        tracking_time_ += dt;
        report_.active |= fault_bit(FaultCode::kTrackingError);
        if (tracking_time_ >= cfg_.tracking_error_time_s)
          raise(first, FaultCode::kTrackingError, kAxisError[j], e[j], cfg_.tracking_error_limit_rad);
      } else {
        tracking_time_ = 0.0;
      }
    }
  } else {
    td_time_ = tracking_time_ = 0.0;
  }
}

Vec3 Supervisor::output_from_controller(const SupervisorInput& in, double dt, std::uint32_t* clipped) noexcept {
  const model::RobotParams& rp = cfg_.robot;
  Vec3 v = in.ctrl.command.voltage_v;
  const double max_step = cfg_.voltage_rate_limit_v_per_s * std::min(dt, cfg_.overrun_factor * cfg_.period_s);
  const Vec3 kappa = control::measured_contraction(rp.muscle, in.meas.actuator_m);
  for (int i = 0; i < 3; ++i) {
    // 1. rate limit from the last voltage sent
    const double d = v[i] - last_out_[i];
    note(FaultCode::kCommandRate, max_step > 0.0 ? std::abs(d) / max_step : 0.0);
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
    const double p_f = model::muscle_pressure(rp.muscle, cfg_.force_command_max_n / (s > 0.0 ? s : 1.0), kappa[i]);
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

  Trip first;
  evaluate(in, dt, fresh, &first);
  if (fresh && finite_measurement(m)) {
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
      out.voltage_v = output_from_controller(in, dt, &clipped);
      report_.clipped = clipped;
      if ((clipped & kClipRate) != 0u) {
        rate_clip_time_ += dt;
        report_.active |= fault_bit(FaultCode::kCommandRate);
      } else {
        rate_clip_time_ = std::max(0.0, rate_clip_time_ - dt);
      }
      if (rate_clip_time_ >= cfg_.rate_clip_fault_time_s) {
        int worst = 0;
        for (int i = 1; i < 3; ++i) {
          if (std::abs(in.ctrl.command.voltage_v[i] - last_out_[i]) >
              std::abs(in.ctrl.command.voltage_v[worst] - last_out_[worst]))
            worst = i;
        }
        raise(&first, FaultCode::kCommandRate, kVoltageName[worst], rate_clip_time_, cfg_.rate_clip_fault_time_s);
      }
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
  latched_ = Trip{};
  text_[0] = '\0';
  reset(last_);
  // The valves were vented: the output restarts from 0 V (and rises at the rate limit).
  last_out_.setZero();
  last_vent_ = true;
  report_ = SupervisorReport{};
  return true;
}

}  // namespace softankle::runtime

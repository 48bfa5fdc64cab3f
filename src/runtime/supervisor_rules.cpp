// The supervisor's rules by family (supervisor_rules.hpp); Supervisor::check (supervisor.cpp) calls them.
#include "softankle/runtime/supervisor_rules.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include "softankle/control/allocation.hpp"
#include "softankle/model/muscle.hpp"

namespace softankle::runtime::detail {

namespace {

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
constexpr const char* kStuckName[kStuckChannels] = {"theta",     "phi",       "actuator1", "actuator2", "actuator3",
                                                    "pressure1", "pressure2", "pressure3", "torque_x",  "torque_y"};

constexpr double kHuge = 1e300;  // a ratio for "beyond any limit" (a finite stand-in for infinity)

bool finite_command(const control::ControlOutput& c) noexcept {
  return c.command.voltage_v.allFinite() && c.tau.allFinite() && c.tau_d_hat.allFinite() && c.force_n.allFinite() &&
         c.pressure_cmd_pa.allFinite();
}

// Positive and finite (NaN fails).
bool positive(double x) noexcept { return x > 0.0 && std::isfinite(x); }

// value / limit for a negative lower limit (both negative): 1 at the limit.
double ratio_below(double value, double limit) noexcept { return limit < 0.0 ? value / limit : kHuge; }

}  // namespace

void RuleSink::raise(FaultCode code, const char* signal, double value, double limit) noexcept {
  *active_ |= fault_bit(code);
  if (first_->code == FaultCode::kNone) *first_ = Trip{code, signal, value, limit};
}

void RuleSink::note(FaultCode code, double ratio) noexcept {
  double& p = peak_ratio_[static_cast<int>(code)];
  if (!(ratio <= p)) p = std::isfinite(ratio) ? ratio : kHuge;
}

bool finite_measurement(const Measurements& m) noexcept {
  return std::isfinite(m.t_s) && m.angles_rad.allFinite() && m.actuator_m.allFinite() &&
         m.pressure_pa.allFinite() && m.force_n.allFinite() && m.torque_nm.allFinite() && std::isfinite(m.supply_pa);
}

// ---- the inputs ---------------------------------------------------------------------------------------------------

InputValidity input_rules(const SupervisorInput& in, RuleSink& sink) noexcept {
  if (in.estop) sink.raise(FaultCode::kEstop, "estop", 1.0, 0.0);
  if (!std::isfinite(in.t_s)) sink.raise(FaultCode::kTiming, "t_s", in.t_s, 0.0);
  if (!positive(in.dt_s)) sink.raise(FaultCode::kTiming, "dt_s", in.dt_s, 0.0);
  InputValidity v;
  v.measurement_finite = finite_measurement(in.meas);
  if (!v.measurement_finite) sink.raise(FaultCode::kNonFiniteMeasurement, "measurement", 0.0, 0.0);
  v.reference_finite = in.ref.q.allFinite() && in.ref.qd.allFinite() && in.ref.qdd.allFinite();
  if (!v.reference_finite) sink.raise(FaultCode::kNonFiniteReference, "reference", 0.0, 0.0);
  if (!finite_command(in.ctrl)) sink.raise(FaultCode::kNonFiniteCommand, "controller_output", 0.0, 0.0);
  if (!in.record_ok) sink.raise(FaultCode::kRecordFailure, "record", 0.0, 0.0);
  return v;
}

void comm_rules(const SupervisorConfig& cfg, bool fresh, int stale_count, std::uint32_t lost_cycles,
                RuleSink& sink) noexcept {
  if (!fresh) sink.mark(FaultCode::kCommWatchdog);
  const auto limit_lost = static_cast<std::uint32_t>(cfg.comm_max_lost_cycles);
  sink.note(FaultCode::kCommWatchdog, cfg.comm_max_lost_cycles > 0
                                          ? std::max<double>(stale_count, lost_cycles) / cfg.comm_max_lost_cycles
                                          : (stale_count > 0 || lost_cycles > 0 ? kHuge : 0.0));
  if (stale_count > cfg.comm_max_lost_cycles)
    sink.raise(FaultCode::kCommWatchdog, "stale_frames", stale_count, cfg.comm_max_lost_cycles);
  else if (lost_cycles > limit_lost)
    sink.raise(FaultCode::kCommWatchdog, "lost_cycles", lost_cycles, cfg.comm_max_lost_cycles);
}

void overrun_rules(const SupervisorConfig& cfg, double dt_s, int* overrun_count, RuleSink& sink) noexcept {
  if (!positive(dt_s)) return;
  if (dt_s >= cfg.stall_s) sink.raise(FaultCode::kLoopOverrun, "dt_s", dt_s, cfg.stall_s);
  const double gross = cfg.overrun_factor * cfg.period_s;
  sink.note(FaultCode::kLoopOverrun, dt_s / gross);
  *overrun_count = dt_s > gross ? *overrun_count + 1 : 0;
  if (*overrun_count > 0) sink.mark(FaultCode::kLoopOverrun);
  if (*overrun_count >= cfg.overrun_cycles) sink.raise(FaultCode::kLoopOverrun, "dt_s", dt_s, gross);
}

void reference_rules(const SupervisorConfig& cfg, const AngleLimits& lim, const control::Reference& ref,
                     RuleSink& sink) noexcept {
  for (int i = 0; i < 2; ++i) {
    const double q = ref.q[i];
    const double mid = 0.5 * (lim.lo[i] + lim.hi[i]), half = 0.5 * (lim.hi[i] - lim.lo[i]);
    sink.note(FaultCode::kReferenceLimit,
              std::max(std::abs(q - mid) / half, std::abs(ref.qd[i]) / cfg.reference_speed_limit_rad_s));
    if (!(lim.lo[i] <= q)) sink.raise(FaultCode::kReferenceLimit, kAxisRef[i], q, lim.lo[i]);
    if (!(q <= lim.hi[i])) sink.raise(FaultCode::kReferenceLimit, kAxisRef[i], q, lim.hi[i]);
    if (!(std::abs(ref.qd[i]) <= cfg.reference_speed_limit_rad_s))
      sink.raise(FaultCode::kReferenceLimit, kAxisRefRate[i], ref.qd[i], cfg.reference_speed_limit_rad_s);
  }
}

// ---- a fresh, finite frame ------------------------------------------------------------------------------------------

void spike_rules(const SupervisorConfig& cfg, const Measurements& m, const Measurements& last, double elapsed,
                 RuleSink& sink) noexcept {
  for (int i = 0; i < 2; ++i) {
    const double jump = std::abs(m.angles_rad[i] - last.angles_rad[i]);
    const double lim = cfg.spike_angle_rad + cfg.spike_angle_rate_rad_s * elapsed;
    sink.note(FaultCode::kSensorSpike, jump / lim);
    if (jump > lim) sink.raise(FaultCode::kSensorSpike, kAxisName[i], jump, lim);
  }
  for (int i = 0; i < 3; ++i) {
    const double jump = std::abs(m.actuator_m[i] - last.actuator_m[i]);
    const double lim = cfg.spike_actuator_m + cfg.spike_actuator_rate_m_s * elapsed;
    sink.note(FaultCode::kSensorSpike, jump / lim);
    if (jump > lim) sink.raise(FaultCode::kSensorSpike, kActuatorName[i], jump, lim);
  }
  for (int i = 0; i < 3 && cfg.pressure_monitors; ++i) {
    const double jump = std::abs(m.pressure_pa[i] - last.pressure_pa[i]);
    const double lim = cfg.spike_pressure_pa + cfg.spike_pressure_rate_pa_s * elapsed;
    sink.note(FaultCode::kSensorSpike, jump / lim);
    if (jump > lim) sink.raise(FaultCode::kSensorSpike, kPressureName[i], jump, lim);
  }
}

void stuck_channels(const Measurements& m, const Vec2& fk_q, const Vec3& p_model, double values[kStuckChannels],
                    double witness[kStuckChannels]) noexcept {
  const double v[kStuckChannels] = {m.angles_rad[0],  m.angles_rad[1],  m.actuator_m[0], m.actuator_m[1],
                                    m.actuator_m[2],  m.pressure_pa[0], m.pressure_pa[1], m.pressure_pa[2],
                                    m.torque_nm[0],   m.torque_nm[1]};
  const double w[kStuckChannels] = {fk_q[0],    fk_q[1],    0.0,        0.0,             0.0,
                                    p_model[0], p_model[1], p_model[2], m.angles_rad[0], m.angles_rad[1]};
  for (int c = 0; c < kStuckChannels; ++c) {
    values[c] = v[c];
    witness[c] = w[c];
  }
}

void restart_stuck(const double values[kStuckChannels], const double witness[kStuckChannels], const Vec2& ik_pose,
                   StuckState* st) noexcept {
  for (int c = 0; c < kStuckChannels; ++c) {
    st->value[c] = values[c];
    st->witness[c] = witness[c];
    st->count[c] = 0;
  }
  for (Vec2& q : st->ik_pose) q = ik_pose;
}

void stuck_rules(const SupervisorConfig& cfg, const double values[kStuckChannels],
                 const double witness[kStuckChannels], const Vec2& ik_pose, const Vec3& home_lengths, bool fk_ok,
                 StuckState* st, RuleSink& sink) noexcept {
  const double threshold[kStuckChannels] = {
      cfg.stuck_angle_witness_rad,   cfg.stuck_angle_witness_rad,   cfg.stuck_actuator_witness_m,
      cfg.stuck_actuator_witness_m,  cfg.stuck_actuator_witness_m,  cfg.stuck_pressure_witness_pa,
      cfg.stuck_pressure_witness_pa, cfg.stuck_pressure_witness_pa, cfg.stuck_torque_witness_rad,
      cfg.stuck_torque_witness_rad};
  bool have_ik = false;
  Vec3 x_ik = Vec3::Zero();  // the IK of ik_pose, once a transducer is compared
  for (int c = 0; c < kStuckChannels; ++c) {
    const bool witness_valid = (c >= 2) || fk_ok;
    const bool transducer = c >= 2 && c < 5;
    if (c >= 8 && !(cfg.check_ft_stuck && cfg.ft_sensor)) continue;
    if (c >= 5 && c < 8 && !cfg.pressure_monitors) continue;
    if (values[c] != st->value[c]) {
      st->value[c] = values[c];
      st->count[c] = 0;
      if (transducer) {
        st->ik_pose[c - 2] = ik_pose;
      } else if (witness_valid) {
        st->witness[c] = witness[c];
      }
      continue;
    }
    if (st->count[c] < cfg.stuck_min_cycles) ++st->count[c];
    if (!witness_valid || st->count[c] < cfg.stuck_min_cycles) continue;
    double moved = 0.0;
    if (transducer) {
      if (!have_ik) {
        x_ik = home_lengths - model::wire_lengths(cfg.robot.geometry, ik_pose);
        have_ik = true;
      }
      const Vec3 x_then = home_lengths - model::wire_lengths(cfg.robot.geometry, st->ik_pose[c - 2]);
      moved = std::abs(x_ik[c - 2] - x_then[c - 2]);
    } else {
      moved = std::abs(witness[c] - st->witness[c]);
    }
    sink.note(FaultCode::kSensorStuck, moved / threshold[c]);
    if (moved > threshold[c]) sink.raise(FaultCode::kSensorStuck, kStuckName[c], moved, threshold[c]);
  }
}

void fk_rules(const SupervisorConfig& cfg, const model::FkResult& fk, const Vec2& angles, double elapsed,
              FkAgreement* st, RuleSink& sink) noexcept {
  bool bad = !fk.converged;
  const char* sig = "fk_residual";
  double val = fk.residual_m, lim = cfg.fk_residual_limit_m;
  sink.note(FaultCode::kFkDisagreement, fk.residual_m / cfg.fk_residual_limit_m);
  if (fk.converged) {
    const Vec2 r = angles - fk.q;
    sink.note(FaultCode::kFkDisagreement, r.cwiseAbs().maxCoeff() / cfg.fk_disagreement_rad);
    for (int i = 0; i < 2; ++i) {
      if (std::abs(r[i]) > cfg.fk_disagreement_rad) {
        bad = true;
        sig = kAxisVsFk[i];
        val = r[i];
        lim = cfg.fk_disagreement_rad;
      }
    }
    // The filter's gain changes only with the frame interval (one period in a steady loop): computed when it does.
    if (elapsed != st->filter_elapsed_s) {
      st->filter_elapsed_s = elapsed;
      st->filter_gain = 1.0 - std::exp(-elapsed / cfg.drift_time_constant_s);
    }
    const double a = st->filter_gain;
    st->drift += a * (r - st->drift);
    sink.note(FaultCode::kSensorDrift, st->drift.cwiseAbs().maxCoeff() / cfg.drift_limit_rad);
    for (int i = 0; i < 2; ++i) {
      if (std::abs(st->drift[i]) > cfg.drift_limit_rad)
        sink.raise(FaultCode::kSensorDrift, kAxisDrift[i], st->drift[i], cfg.drift_limit_rad);
    }
  }
  st->bad_count = bad ? st->bad_count + 1 : 0;
  if (bad) sink.mark(FaultCode::kFkDisagreement);
  if (st->bad_count >= cfg.fk_disagreement_cycles) sink.raise(FaultCode::kFkDisagreement, sig, val, lim);
}

void angle_rules(const AngleLimits& lim, const Vec2& angles, bool fk_ok, const Vec2& fk_q, RuleSink& sink) noexcept {
  for (int i = 0; i < 2; ++i) {
    const double q = angles[i];
    const double mid = 0.5 * (lim.lo[i] + lim.hi[i]), half = 0.5 * (lim.hi[i] - lim.lo[i]);
    sink.note(FaultCode::kAngleLimit, std::abs(q - mid) / half);
    if (fk_ok) sink.note(FaultCode::kAngleLimit, std::abs(fk_q[i] - mid) / half);
    if (!(lim.lo[i] <= q)) sink.raise(FaultCode::kAngleLimit, kAxisName[i], q, lim.lo[i]);
    if (!(q <= lim.hi[i])) sink.raise(FaultCode::kAngleLimit, kAxisName[i], q, lim.hi[i]);
    if (fk_ok) {
      const double qf = fk_q[i];
      if (!(lim.lo[i] <= qf)) sink.raise(FaultCode::kAngleLimit, kAxisFkName[i], qf, lim.lo[i]);
      if (!(qf <= lim.hi[i])) sink.raise(FaultCode::kAngleLimit, kAxisFkName[i], qf, lim.hi[i]);
    }
  }
}

void VelocityWindow::restart() noexcept {
  head = 0;
  count = 0;
}

void VelocityWindow::restart(const Vec2& q0, double t0) noexcept {
  head = 0;
  q[0] = q0;
  t[0] = t0;
  count = 1;
}

void velocity_rules(const SupervisorConfig& cfg, const Vec2& angles, double t_s, VelocityWindow* w,
                    RuleSink& sink) noexcept {
  constexpr int kSize = VelocityWindow::kMaxWindow + 1;
  w->head = (w->head + 1) % kSize;
  w->q[w->head] = angles;
  w->t[w->head] = t_s;
  w->count = std::min(w->count + 1, kSize);
  const int n = cfg.velocity_window_cycles;
  if (w->count <= n) return;
  const int tail = (w->head - n + kSize) % kSize;
  const double span = w->t[w->head] - w->t[tail];
  if (!(span > 0.0)) return;
  const Vec2 v = (w->q[w->head] - w->q[tail]) / span;
  sink.note(FaultCode::kVelocityLimit, v.cwiseAbs().maxCoeff() / cfg.velocity_limit_rad_s);
  for (int i = 0; i < 2; ++i) {
    if (!(std::abs(v[i]) <= cfg.velocity_limit_rad_s))
      sink.raise(FaultCode::kVelocityLimit, kAxisRate[i], v[i], cfg.velocity_limit_rad_s);
  }
}

MeasuredMuscleLaw measured_muscle_law(const model::MuscleParams& m, const Vec3& actuator_m) noexcept {
  const Vec3 kappa = control::measured_contraction(m, actuator_m);
  MeasuredMuscleLaw law;
  for (int i = 0; i < 3; ++i) model::muscle_affine(m, kappa[i], &law.slope[i], &law.offset[i]);
  return law;
}

double law_force(const MeasuredMuscleLaw& law, int i, double pressure_pa) noexcept {
  const double f = law.slope[i] * pressure_pa + law.offset[i];
  if (std::isnan(f)) return f;
  return f > 0.0 ? f : 0.0;
}

double law_pressure(const MeasuredMuscleLaw& law, int i, double force_n) noexcept {
  if (!(law.slope[i] > 0.0)) return std::numeric_limits<double>::quiet_NaN();
  return (force_n - law.offset[i]) / law.slope[i];
}

void muscle_rules(const SupervisorConfig& cfg, const Measurements& m, const Vec3& p_model, double elapsed,
                  MuscleState* st, RuleSink& sink) noexcept {
  muscle_rules(cfg, m, measured_muscle_law(cfg.robot.muscle, m.actuator_m), p_model, elapsed, st, sink);
}

void muscle_rules(const SupervisorConfig& cfg, const Measurements& m, const MeasuredMuscleLaw& law,
                  const Vec3& p_model, double elapsed, MuscleState* st, RuleSink& sink) noexcept {
  const model::RobotParams& rp = cfg.robot;
  // Pressures (plausible range), forces (nominal model at the measured contraction), supply.
  if (cfg.pressure_monitors) {
    int worst = -1;
    for (int i = 0; i < 3; ++i) {
      const double p = m.pressure_pa[i];
      sink.note(FaultCode::kPressureLimit,
                p >= 0.0 ? p / cfg.pressure_measured_max_pa : ratio_below(p, cfg.pressure_measured_min_pa));
      if (!(cfg.pressure_measured_min_pa <= p && p <= cfg.pressure_measured_max_pa)) worst = i;
    }
    st->pressure_count = worst >= 0 ? st->pressure_count + 1 : 0;
    if (worst >= 0) {
      const double p = m.pressure_pa[worst];
      const double lim = p > cfg.pressure_measured_max_pa ? cfg.pressure_measured_max_pa : cfg.pressure_measured_min_pa;
      sink.mark(FaultCode::kPressureLimit);
      if (st->pressure_count >= cfg.pressure_limit_cycles)
        sink.raise(FaultCode::kPressureLimit, kPressureName[worst], p, lim);
    }
  }
  if (cfg.pressure_monitors) {
    int worst = -1;
    double worst_f = 0.0;
    for (int i = 0; i < 3; ++i) {
      const double f = law_force(law, i, m.pressure_pa[i]) * rp.muscle_force_scale[static_cast<std::size_t>(i)];
      sink.note(FaultCode::kForceLimit, f / cfg.force_measured_max_n);
      if (!(f <= cfg.force_measured_max_n) && (worst < 0 || f > worst_f)) {
        worst = i;
        worst_f = f;
      }
    }
    st->force_count = worst >= 0 ? st->force_count + 1 : 0;
    if (worst >= 0) {
      sink.mark(FaultCode::kForceLimit);
      if (st->force_count >= cfg.force_limit_cycles)
        sink.raise(FaultCode::kForceLimit, kForceName[worst], worst_f, cfg.force_measured_max_n);
    }
  }
  {
    const bool low = !(m.supply_pa >= cfg.supply_min_pa);
    sink.note(FaultCode::kSupplyLow,
              m.supply_pa > 0.0 ? cfg.supply_min_pa / m.supply_pa : (cfg.supply_min_pa > 0.0 ? kHuge : 0.0));
    st->supply_count = low ? st->supply_count + 1 : 0;
    if (low) {
      sink.mark(FaultCode::kSupplyLow);
      if (st->supply_count >= cfg.supply_low_cycles)
        sink.raise(FaultCode::kSupplyLow, "supply", m.supply_pa, cfg.supply_min_pa);
    }
  }
  // Pressure tracking: the measured pressures against a nominal valve model of the commands that went out.
  for (int i = 0; i < 3 && cfg.pressure_monitors; ++i) {
    const double r = m.pressure_pa[i] - p_model[i];
    sink.note(FaultCode::kPressureTracking, std::abs(r) / cfg.pressure_residual_limit_pa);
    if (std::abs(r) > cfg.pressure_residual_limit_pa) {
      st->residual_time[i] += elapsed;
      sink.mark(FaultCode::kPressureTracking);
      if (st->residual_time[i] >= cfg.pressure_residual_time_s)
        sink.raise(FaultCode::kPressureTracking, kPressureName[i], r, cfg.pressure_residual_limit_pa);
    } else {
      st->residual_time[i] = 0.0;
    }
  }
}

void interaction_torque_rules(const SupervisorConfig& cfg, const Vec3& torque_nm, double elapsed, double* time_over,
                              RuleSink& sink) noexcept {
  if (!cfg.ft_sensor) return;
  const int i = std::abs(torque_nm[0]) >= std::abs(torque_nm[1]) ? 0 : 1;
  const double tq = torque_nm[i];
  sink.note(FaultCode::kTorqueBudget, std::abs(tq) / cfg.interaction_torque_budget_nm);
  if (std::abs(tq) > cfg.interaction_torque_budget_nm) {
    *time_over += elapsed;
    sink.mark(FaultCode::kTorqueBudget);
    if (*time_over >= cfg.interaction_torque_time_s)
      sink.raise(FaultCode::kTorqueBudget, kTorqueName[i], tq, cfg.interaction_torque_budget_nm);
  } else {
    *time_over = 0.0;
  }
}

// ---- the controller's use of the platform -------------------------------------------------------------------------

void controller_use_rules(const SupervisorConfig& cfg, const SupervisorInput& in, double dt, bool fresh,
                          const InputValidity& valid, ControllerUseState* st, RuleSink& sink) noexcept {
  const Vec2& td = in.ctrl.tau_d_hat;
  const int i = std::abs(td[0]) >= std::abs(td[1]) ? 0 : 1;
  sink.note(FaultCode::kTorqueBudget, std::abs(td[i]) / cfg.disturbance_budget_nm);
  if (std::abs(td[i]) > cfg.disturbance_budget_nm) {
    st->disturbance_time += dt;
    sink.mark(FaultCode::kTorqueBudget);
    if (st->disturbance_time >= cfg.disturbance_time_s)
      sink.raise(FaultCode::kTorqueBudget, kAxisTauD[i], td[i], cfg.disturbance_budget_nm);
  } else {
    st->disturbance_time = 0.0;
  }
  if (cfg.tracking_error_limit_rad > 0.0 && fresh && valid.measurement_finite && valid.reference_finite) {
    const Vec2 e = in.meas.angles_rad - in.ref.q;
    const int j = std::abs(e[0]) >= std::abs(e[1]) ? 0 : 1;
    sink.note(FaultCode::kTrackingError, std::abs(e[j]) / cfg.tracking_error_limit_rad);
    if (std::abs(e[j]) > cfg.tracking_error_limit_rad) {
      st->tracking_time += dt;
      sink.mark(FaultCode::kTrackingError);
      if (st->tracking_time >= cfg.tracking_error_time_s)
        sink.raise(FaultCode::kTrackingError, kAxisError[j], e[j], cfg.tracking_error_limit_rad);
    } else {
      st->tracking_time = 0.0;
    }
  }
}

void command_rate_rules(const SupervisorConfig& cfg, bool rate_clipped, double dt, const Vec3& requested_v,
                        const Vec3& last_out_v, double* clip_time, RuleSink& sink) noexcept {
  if (rate_clipped) {
    *clip_time += dt;
    sink.mark(FaultCode::kCommandRate);
  } else {
    *clip_time = std::max(0.0, *clip_time - dt);
  }
  if (*clip_time >= cfg.rate_clip_fault_time_s) {
    int worst = 0;
    for (int i = 1; i < 3; ++i) {
      if (std::abs(requested_v[i] - last_out_v[i]) > std::abs(requested_v[worst] - last_out_v[worst])) worst = i;
    }
    sink.raise(FaultCode::kCommandRate, kVoltageName[worst], *clip_time, cfg.rate_clip_fault_time_s);
  }
}

}  // namespace softankle::runtime::detail

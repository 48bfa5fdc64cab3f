#include "softankle/control/pid.hpp"

#include <Eigen/Dense>
#include <cmath>
#include <cstdio>
#include <string>

#include "controller_util.hpp"
#include "softankle/model/dynamics.hpp"
#include "softankle/model/kinematics.hpp"
#include "softankle/model/muscle.hpp"
#include "softankle/model/valve.hpp"

namespace softankle::control {
namespace {

// key[i] >= 0 per element; `unit` scales the value to the unit of the configuration file's key.
template <int N>
void non_negative(std::vector<GainCondition>* out, const std::string& key, const Eigen::Matrix<double, N, 1>& v,
                  double unit = 1.0) {
  for (int i = 0; i < N; ++i) {
    const std::string idx = std::to_string(i);
    out->push_back({key + "[" + idx + "] >= 0", key + "[" + idx + "]", v[i] * unit,
                    v[i] >= 0.0 && std::isfinite(v[i])});
  }
}

void common_conditions(std::vector<GainCondition>* out, const VelocityFilterConfig& vel,
                       const AllocationConfig& alloc) {
  out->push_back({"velocity.cutoff_hz > 0", "velocity.cutoff_hz", vel.cutoff_hz,
                  vel.cutoff_hz > 0.0 && std::isfinite(vel.cutoff_hz)});
  const char* why = validate(alloc);
  out->push_back({std::string("allocation valid") + (why[0] != '\0' ? std::string(": ") + why : std::string()),
                  "allocation", alloc.pretension_n, why[0] == '\0'});
}

double clamp_abs(double x, double limit) noexcept { return x > limit ? limit : (x < -limit ? -limit : x); }

}  // namespace

// ---- joint-space PID --------------------------------------------------------------------------------------------
std::vector<GainCondition> pid_conditions(const PidConfig& c) {
  std::vector<GainCondition> out;
  non_negative<2>(&out, "gains.kp", c.kp);
  non_negative<2>(&out, "gains.ki", c.ki);
  non_negative<2>(&out, "gains.kd", c.kd);
  non_negative<2>(&out, "gains.integral_limit_nm", c.integral_limit_nm);
  common_conditions(&out, c.velocity, c.allocation);
  if (c.use_observer) {
    const char* why = validate(c.observer);
    out.push_back({std::string("observer valid") + (why[0] != '\0' ? std::string(": ") + why : std::string()),
                   "observer", c.observer.xi2[0], why[0] == '\0'});
  }
  return out;
}

namespace {
const PidConfig& checked(const PidConfig& c) {
  check_conditions(pid_conditions(c));
  return c;
}
const ActuatorPidConfig& checked(const ActuatorPidConfig& c) {
  check_conditions(actuator_pid_conditions(c));
  return c;
}
}  // namespace

PidController::PidController(const PidConfig& cfg, const model::RobotParams& model)
    : cfg_(checked(cfg)), model_(model), velocity_(cfg.velocity), observer_(cfg.observer, model.body) {
  reset(Measurements{});
}

void PidController::reset(const Measurements& first) noexcept {
  state_ = PidState{};
  const Vec2 q0 = first.angles_rad.allFinite() ? first.angles_rad : Vec2::Zero();
  velocity_.reset(&state_.velocity, q0);
  state_.velocity.initialised = first.angles_rad.allFinite();
  observer_.reset(&state_.observer, q0, Vec2::Zero());
  state_.last_output = detail::holding_output(model_, cfg_.allocation, first);
}

Status PidController::step(const Measurements& meas, const Reference& ref, double dt, ControlOutput* out) noexcept {
  Status status = Status::kOk;
  const double h = detail::sanitize_dt(dt, model_.integrator.control_period_s, &status);
  if (detail::hold_on_nonfinite(meas, ref, h, state_.last_output, &state_.held_dt, &state_.velocity.pending_dt, out))
    return Status::kNonFinite;
  const Vec2 q = meas.angles_rad;
  const double period = h + state_.held_dt;
  state_.held_dt = 0.0;
  velocity_.update(&state_.velocity, q, h);
  const Vec2 qd = state_.velocity.v;
  const Vec2 e = ref.q - q;
  const Vec2 ed = ref.qd - qd;

  std::uint32_t flags = kFlagNone;
  for (int i = 0; i < 2; ++i) {
    // Conditional integration: hold while the last torque fell short in the direction this error pushes.
    const bool blocked = std::abs(state_.unmet_torque[i]) > 1e-9 && state_.unmet_torque[i] * e[i] > 0.0;
    if (!blocked) state_.integral[i] += period * e[i];
    if (cfg_.ki[i] > 0.0) {
      state_.integral[i] = clamp_abs(state_.integral[i], cfg_.integral_limit_nm[i] / cfg_.ki[i]);
    } else {
      state_.integral[i] = 0.0;
    }
  }
  Vec2 tau = cfg_.kp.cwiseProduct(e) + cfg_.ki.cwiseProduct(state_.integral) + cfg_.kd.cwiseProduct(ed);
  detail::PoseModel pm;
  detail::pose_model(model_, q, qd, &pm);
  if (cfg_.gravity_compensation) tau += model::gravity_vector(model_.body, q);
  Vec2 tau_d_hat = Vec2::Zero();
  if (cfg_.use_observer) {
    tau_d_hat = observer_.estimate(&state_.observer, q, qd, period);
    if (state_.observer.at_bound) flags |= kFlagObserverBound;
    tau -= tau_d_hat;
  }

  const Vec3 kappa = detail::contraction_or_ik(model_, meas.actuator_m, q, &flags);
  ValveAllocation a;
  torque_to_valves(model_, cfg_.allocation, pm.J, kappa, tau, &a);
  if (cfg_.use_observer) observer_.record(&state_.observer, q, qd, pm.M, pm.c_qd_plus_g, a.tau_achieved);
  state_.unmet_torque = tau - a.tau_achieved;

  out->q_hat = q;
  out->qd_hat = qd;
  out->e1 = q - ref.q;
  out->s = Vec2::Zero();
  out->tau = tau;
  out->tau_d_hat = tau_d_hat;
  out->beta_hat = Vec2::Zero();
  out->flags = flags;
  detail::fill_from_allocation(a, out);
  state_.last_output = *out;
  ++state_.steps;
  return detail::status_from_flags(out->flags, status);
}

// ---- per-actuator PID -------------------------------------------------------------------------------------------
std::vector<GainCondition> actuator_pid_conditions(const ActuatorPidConfig& c) {
  std::vector<GainCondition> out;
  // Reported in the units of config/controllers/actuator-pid.yaml: 1 bar/mm = 1e8 Pa/m.
  non_negative<3>(&out, "gains.kp_bar_per_mm", c.kp, 1e-8);
  non_negative<3>(&out, "gains.ki_bar_per_mm_s", c.ki, 1e-8);
  non_negative<3>(&out, "gains.kd_bar_s_per_mm", c.kd, 1e-8);
  non_negative<3>(&out, "gains.integral_limit_bar", c.integral_limit_pa, 1e-5);
  common_conditions(&out, c.velocity, c.allocation);
  return out;
}

ActuatorPidController::ActuatorPidController(const ActuatorPidConfig& cfg, const model::RobotParams& model)
    : cfg_(checked(cfg)), model_(model), rate_(cfg.velocity) {
  reset(Measurements{});
}

void ActuatorPidController::reset(const Measurements& first) noexcept {
  state_ = ActuatorPidState{};
  const Vec2 q0 = first.angles_rad.allFinite() ? first.angles_rad : Vec2::Zero();
  std::uint32_t flags = kFlagNone;
  const Vec3 kappa0 = detail::contraction_or_ik(model_, first.actuator_m, q0, &flags);
  // Actuator positions consistent with the contractions used (x = L_n (kappa - kappa_home)).
  const Vec3 x0 = model_.muscle.nominal_length_m * (kappa0 - Vec3::Constant(model_.muscle.home_contraction));
  rate_.reset(&state_.rate, x0);
  state_.last_output = detail::holding_output(model_, cfg_.allocation, first);
}

Status ActuatorPidController::step(const Measurements& meas, const Reference& ref, double dt,
                                   ControlOutput* out) noexcept {
  Status status = Status::kOk;
  const double h = detail::sanitize_dt(dt, model_.integrator.control_period_s, &status);
  if (detail::hold_on_nonfinite(meas, ref, h, state_.last_output, &state_.held_dt, &state_.rate.pending_dt, out))
    return Status::kNonFinite;
  const Vec2 q = meas.angles_rad;
  const double period = h + state_.held_dt;
  state_.held_dt = 0.0;
  std::uint32_t flags = kFlagNone;
  const model::MuscleParams& mp = model_.muscle;
  const Vec3 kappa = detail::contraction_or_ik(model_, meas.actuator_m, q, &flags);
  const Vec3 x = mp.nominal_length_m * (kappa - Vec3::Constant(mp.home_contraction));
  rate_.update(&state_.rate, x, h);
  const Vec3 xd = state_.rate.v;

  // Desired actuator positions and rates from the inverse kinematics of the reference (x = -(l - l_home)).
  Vec3 l_d;
  Mat32 J_d;
  model::wire_lengths_and_jacobian(model_.geometry, ref.q, &l_d, &J_d);
  const Vec3 kappa_d = model::contraction_from_lengths(model_.geometry, mp, l_d);
  const Vec3 x_d = mp.nominal_length_m * (kappa_d - Vec3::Constant(mp.home_contraction));
  const Vec3 xd_d = -J_d * ref.qd;

  // Feed-forward: the pressures that hold the desired pose against the nominal gravity with the pretension.
  ValveAllocation ff;
  torque_to_valves(model_, cfg_.allocation, J_d, kappa_d, model::gravity_vector(model_.body, ref.q), &ff);

  const Vec3 e = x_d - x;
  const Vec3 ed = xd_d - xd;
  const double p_min = cfg_.allocation.pressure_min_pa, p_max = cfg_.allocation.pressure_max_pa;
  Vec3 p_unclamped, p;
  for (int i = 0; i < 3; ++i) {
    const bool blocked = state_.saturation[i] * e[i] > 0.0;  // clipped high and wanting more, or low and less
    if (!blocked) state_.integral[i] += period * e[i];
    if (cfg_.ki[i] > 0.0) {
      state_.integral[i] = clamp_abs(state_.integral[i], cfg_.integral_limit_pa[i] / cfg_.ki[i]);
    } else {
      state_.integral[i] = 0.0;
    }
    p_unclamped[i] = ff.pressure_pa[i] + cfg_.kp[i] * e[i] + cfg_.ki[i] * state_.integral[i] + cfg_.kd[i] * ed[i];
    if (!std::isfinite(p_unclamped[i])) {
      p_unclamped[i] = p_min;
      flags |= kFlagNonFiniteInput;
    }
    if (p_unclamped[i] > p_max) {
      p[i] = p_max;
      state_.saturation[i] = 1.0;
      flags |= kFlagPressureSaturated;
    } else if (p_unclamped[i] < p_min) {
      p[i] = p_min;
      state_.saturation[i] = -1.0;
      flags |= kFlagPressureSaturated;
    } else {
      p[i] = p_unclamped[i];
      state_.saturation[i] = 0.0;
    }
  }

  // Diagnostics in joint space: the torque the (nominal) muscles give at these pressures.
  const Mat32 J = model::wire_jacobian(model_.geometry, q);
  Vec3 f_demand, f_achieved;
  ValveAllocation a;
  for (int i = 0; i < 3; ++i) {
    const double scale = model_.muscle_force_scale[static_cast<std::size_t>(i)];
    f_demand[i] = scale * model::muscle_force(mp, p_unclamped[i], kappa[i]);
    f_achieved[i] = scale * model::muscle_force(mp, p[i], kappa[i]);
    if (!std::isfinite(f_demand[i])) f_demand[i] = 0.0;
    if (!std::isfinite(f_achieved[i])) f_achieved[i] = 0.0;
    a.pressure_pa[i] = p[i];
    a.voltage_v[i] = model::valve_voltage_from_pressure(model_.valve, p[i]);
  }
  a.force_cmd_n = f_achieved;
  a.force_achieved_n = f_achieved;
  a.tau_achieved = -J.transpose() * f_achieved;
  a.flags = kFlagNone;

  out->q_hat = q;
  out->qd_hat = Vec2::Zero();
  out->e1 = q - ref.q;
  out->s = Vec2::Zero();
  out->tau = -J.transpose() * f_demand;
  out->tau_d_hat = Vec2::Zero();
  out->beta_hat = Vec2::Zero();
  out->flags = flags;
  detail::fill_from_allocation(a, out);
  state_.last_output = *out;
  ++state_.steps;
  return detail::status_from_flags(out->flags, status);
}

}  // namespace softankle::control

#include "softankle/sim/plant.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>

#include "softankle/control/trajectory.hpp"
#include "softankle/core/fastmath.hpp"
#include "softankle/model/dynamics.hpp"
#include "softankle/model/friction.hpp"
#include "softankle/model/kinematics.hpp"
#include "softankle/model/muscle.hpp"
#include "softankle/sim/integrators.hpp"

namespace softankle::sim {

namespace {
using X = StateVec<10>;

[[gnu::always_inline]] inline X pack(const PlantContinuous& c) {
  X x;
  x.segment<2>(0) = c.q;
  x.segment<2>(2) = c.qd;
  x.segment<3>(4) = c.pressure_pa;
  x.segment<3>(7) = c.hysteresis_z;
  return x;
}
[[gnu::always_inline]] inline PlantContinuous unpack(const X& x) {
  PlantContinuous c;
  c.q = x.segment<2>(0);
  c.qd = x.segment<2>(2);
  c.pressure_pa = x.segment<3>(4);
  c.hysteresis_z = x.segment<3>(7);
  return c;
}


// Generalised torque of the strap/soft tissue that resists the misaligned ankle centre moving away from where the
// (fixed) shank holds it, plus the tissue force in the fixed frame.
Vec2 misalignment_torque(const model::Subject& s, const Vec2& q, const Vec2& qd, Vec3* force_fixed) {
  const Vec3& a = s.ankle_offset;
  const Vec3 d = model::rotation(q) * a - a;
  const Mat32 Jp = model::point_jacobian(q, a);
  const Vec3 f = -s.tissue_stiffness_n_per_m * d - s.tissue_damping_ns_per_m * (Jp * qd);
  if (force_fixed != nullptr) *force_fixed = f;
  return Jp.transpose() * f;
}
}  // namespace

// Effects switched off are zeroed, so that the model functions need no flags.
model::EffectsParams effective_effects(model::EffectsParams e) {
  if (!e.hysteresis) e.hysteresis_band = 0.0;
  if (!e.muscle_damping) e.muscle_damping_ns_per_m = 0.0;
  if (!e.pulley_friction) e.pulley_mu = 0.0;
  if (!e.joint_friction) {
    e.joint_viscous.setZero();
    e.joint_coulomb.setZero();
  }
  return e;
}


// Everything that depends on the pose only, computed once per derivative evaluation: model::PoseTrig (two
// sine-cosine pairs and the rotation products, model/kinematics.hpp), or its sines and cosines from a nearby
// reference pose (Plant.FusedDerivativeEqualsTheModelFunctions checks the derivative built on it against the model
// functions).
struct Plant::PoseTerms : model::PoseTrig {
  using model::PoseTrig::PoseTrig;
  PoseTerms(const Vec2& q, const PlantInputs& in) {
    near_sincos(q[0], in.pose_ref_q[0], in.pose_ref_cos[0], in.pose_ref_sin[0], &ct, &st);
    near_sincos(q[1], in.pose_ref_q[1], in.pose_ref_cos[1], in.pose_ref_sin[1], &cp, &sp);
  }
  // cos and sin of q from those of a nearby q0: cos(q0 + d) = c0 cos d - s0 sin d, sin(q0 + d) = s0 cos d + c0 sin d,
  // with cos d and sin d by their series to d^8 and d^9 (truncation below 3e-20 for |d| <= 0.05 rad; one RK4
  // sub-step moves the pose by less than 2e-3 rad at 4 rad/s).
  static void near_sincos(double q, double q0, double c0, double s0, double* c, double* s) noexcept {
    const double d = q - q0;
    if (!(std::abs(d) <= 0.05)) {
      sincos_inline(q, s, c);
      return;
    }
    const double d2 = d * d, d4 = d2 * d2;
    const double cd = (1.0 - d2 * (1.0 / 2)) + d4 * ((1.0 / 24 - d2 * (1.0 / 720)) + d4 * (1.0 / 40320));
    const double sd = d * ((1.0 - d2 * (1.0 / 6)) + d4 * ((1.0 / 120 - d2 * (1.0 / 5040)) + d4 * (1.0 / 362880)));
    *c = c0 * cd - s0 * sd;
    *s = s0 * cd + c0 * sd;
  }
};

model::RobotParams make_nominal_robot(const model::RobotParams& robot) {
  model::RobotParams r = robot;
  r.effects.hysteresis = false;
  r.effects.muscle_damping = false;
  r.effects.pulley_friction = false;
  r.effects.joint_friction = false;
  r.effects.valve_accuracy = false;
  return r;
}

model::RobotParams make_true_robot(const model::RobotParams& nominal, const model::TruthOffsets& o,
                                   std::uint64_t seed) {
  model::RobotParams r = nominal;
  r.body.mass_kg *= o.mass_scale;
  r.body.inertia_O *= o.mass_scale;
  r.body.com += o.com_offset;
  Rng rng(Rng::derive(seed, 0x7472757468ull));  // "truth"
  for (double& s : r.muscle_force_scale) s *= o.muscle_force_scale * (1.0 + o.muscle_spread * rng.uniform(-1.0, 1.0));
  r.valve.time_constant_scale *= o.valve_time_constant_scale;
  if (!o.unmodelled_effects) r = make_nominal_robot(r);
  return r;
}

Plant::Plant(const PlantConfig& cfg) : cfg_(cfg) {
  cfg_.robot.effects = effective_effects(cfg.robot.effects);
  body_ = cfg_.robot.body;
  if (cfg_.subject) body_ = model::combine(body_, model::foot_body(*cfg_.subject));
  cfg_.platform_mass_includes_foot = cfg_.subject.has_value();
  home_lengths_ = model::home_lengths(cfg_.robot.geometry);
  if (cfg_.subject) {
    passive_ = model::passive_constants(cfg_.subject->impedance, cfg_.subject->rom);
    // The patient's effort and spasticity cost nothing unless they are there: one flag each on the hot path.
    effort_on_ = cfg_.patient_path != nullptr && model::effort_active(cfg_.subject->effort);
    spasticity_on_ = model::spasticity_active(cfg_.subject->spasticity);
    if (effort_on_) noise_ = model::motor_noise(cfg_.subject->effort, cfg_.robot.integrator.control_period_s);
  }
  reset();
}

void Plant::reset(const Vec2& q0, double pretension_n) {
  const auto& rp = cfg_.robot;
  state_ = PlantState{};
  state_.x.q = q0;
  Vec3 l;
  Mat32 J;
  model::wire_lengths_and_jacobian(rp.geometry, q0, &l, &J);
  // Static balance: -J^T F = G - tau_h, with the smallest internal force that gives every wire the pretension.
  Vec2 need = model::gravity_vector(body_, q0);
  if (cfg_.subject) {
    need -= model::passive_torque(cfg_.subject->impedance, cfg_.subject->rom, q0, Vec2::Zero());
    need -= misalignment_torque(*cfg_.subject, q0, Vec2::Zero(), nullptr);
    if (effort_on_) {
      // The motor noise starts from its stationary distribution, on a stream of its own (no other draw moves).
      state_.effort_rng.reseed(Rng::derive(cfg_.seed, 0x6566666f7274ull));  // "effort"
      if (noise_.on()) {
        const double w0 = state_.effort_rng.normal(), w1 = state_.effort_rng.normal();
        state_.motor_noise_nm = Vec2(noise_.sigma_nm[0] * w0, noise_.sigma_nm[1] * w1);
      }
      // The patient holds the path's start as the platform is put at rest there.
      need -= model::voluntary_torque(cfg_.subject->effort, effort_drive(0.0), q0, Vec2::Zero());
    }
  }
  const Vec3 Fp = -J * (J.transpose() * J).ldlt().solve(need);
  const Vec3 n = model::null_vector(J);
  double lambda = 0.0;
  for (int i = 0; i < 3; ++i) {
    if (n[i] > 1e-9) lambda = std::max(lambda, (pretension_n - Fp[i]) / n[i]);
  }
  const Vec3 F = Fp + lambda * n;
  const Vec3 kappa = model::contraction_from_lengths(rp.geometry, rp.muscle, l);
  for (int i = 0; i < 3; ++i) {
    const auto iu = static_cast<std::size_t>(i);
    double p = model::muscle_pressure(rp.muscle, F[i] / rp.muscle_force_scale[iu], kappa[i]);
    if (!std::isfinite(p)) p = 0.0;
    p = std::clamp(p, 0.0, rp.valve.muscle_clamp_pa);
    state_.x.pressure_pa[i] = p;
    state_.delay[iu].reset(p);
    state_.last_command_pa[i] = p;
    state_.valve_play_pa[i] = p;  // the regulator settled at the starting pressure
  }
  Rng rng(Rng::derive(cfg_.seed, 0x76616c7665ull));  // "valve"
  for (int i = 0; i < 3; ++i) state_.repeat_offset_fs[i] = rp.valve.repeatability_fs * rng.uniform(-1.0, 1.0);
  state_.sensors.reset(Rng::derive(cfg_.seed, 0x73656e73ull));  // "sens"
  state_.sensors.noise = cfg_.sensor_noise;
  update_outputs();
}


// Inlined into each caller, so that a derivative keeps its terms in registers and drops the outputs it does not use.
[[gnu::always_inline]] inline void Plant::state_terms(const PlantContinuous& x, const PoseTerms& pose, bool actuated,
                                                      StateTerms* out) const noexcept {
  const auto& rp = cfg_.robot;
  const auto& e = rp.effects;
  StateTerms& st = *out;
  Vec2 tau = Vec2::Zero();
  if (actuated) {
    // Divisions are the slowest arithmetic of the derivative: the invariant ones are made products.
    const double inv_nominal_length = 1.0 / rp.muscle.nominal_length_m;
    for (int i = 0; i < 3; ++i) {
      const auto iu = static_cast<std::size_t>(i);
      const Vec3& b = rp.geometry.b_moving[iu];
      const PoseTerms::Rotated rb = pose.rotate(b);
      const Vec3 L = rb.Rb + rp.geometry.P - rp.geometry.B_fixed[iu];
      const double l = L.norm();
      const Vec3 u = L * (1.0 / l);
      const double Ji0 = u.dot(rb.dRt_b), Ji1 = u.dot(rb.dRp_b);
      const double ldot = Ji0 * x.qd[0] + Ji1 * x.qd[1];
      const double kappa = rp.muscle.home_contraction - (l - home_lengths_[i]) * inv_nominal_length;
      const double kappa_dot = -ldot * inv_nominal_length;
      double F = 0.0;
      if (!state_.faults.burst[iu]) {
        F = model::plant_muscle_force(rp.muscle, e, x.pressure_pa[i], kappa, kappa_dot, x.hysteresis_z[i]) *
            rp.muscle_force_scale[iu];
      }
      const double T = (e.pulley_mu > 0.0) ? model::capstan_platform_tension(e, F, ldot) : F;
      tau[0] -= Ji0 * T;  // tau_w = -J^T T
      tau[1] -= Ji1 * T;
      st.dz[i] = (e.hysteresis_band > 0.0) ? model::hysteresis_rate(e, x.hysteresis_z[i], kappa_dot) : 0.0;
      st.l[i] = l;
      st.force[i] = F;
      st.tension[i] = T;
    }
    tau += model::joint_friction_torque(e, x.qd);  // it opposes qd (model/friction.hpp): added, not subtracted
  } else {
    st.dz.setZero();
    st.force.setZero();
    st.tension.setZero();
  }
  if (cfg_.subject) {
    const model::Subject& s = *cfg_.subject;
    st.passive = model::passive_torque(s.impedance, s.rom, x.q, x.qd, passive_);
    // Misaligned ankle centre held by the tissue (see misalignment_torque).
    const Vec3& a = s.ankle_offset;
    const PoseTerms::Rotated ra = pose.rotate(a);
    const Mat32 Ja = pose.point_jacobian(ra);
    st.tissue_force = -s.tissue_stiffness_n_per_m * (ra.Rb - a) - s.tissue_damping_ns_per_m * (Ja * x.qd);
    st.tissue_torque = Ja.transpose() * st.tissue_force;
    tau += st.passive + st.tissue_torque;
    if (spasticity_on_) {
      st.spastic = model::spastic_torque(s.spasticity, x.qd);
      tau += st.spastic;
    }
  }
  st.tau = tau;
  // Rigid body: M = E^T I E, C from the Christoffel symbols of M (which depends on theta only), G = dV/dq.
  const Mat3& I = body_.inertia_O;
  const double c = pose.ct, sn = pose.st;
  st.m00 = I(0, 0);
  st.m01 = I(0, 1) * c - I(0, 2) * sn;
  st.m11 = I(1, 1) * c * c - 2.0 * I(1, 2) * c * sn + I(2, 2) * sn * sn;
  const double D01 = -I(0, 1) * sn - I(0, 2) * c;
  const double D11 = -2.0 * I(1, 1) * c * sn - 2.0 * I(1, 2) * (c * c - sn * sn) + 2.0 * I(2, 2) * sn * c;
  // C qd with D = dM/dtheta, D00 = 0: (C qd)_0 = -D11 qd1^2 / 2, (C qd)_1 = D01 qd0^2 + D11 qd0 qd1.
  const double qd0 = x.qd[0], qd1 = x.qd[1];
  const Vec2 Cqd(-0.5 * D11 * qd1 * qd1, D01 * qd0 * qd0 + D11 * qd0 * qd1);
  const double mg = body_.mass_kg * kGravity;
  const PoseTerms::Rotated rc = pose.rotate(body_.com);
  st.bias = Cqd + Vec2(mg * rc.dRt_b.z(), mg * rc.dRp_b.z());  // + G = dV/dq with V = m g (R c)_z
}

[[gnu::always_inline]] inline PlantContinuous Plant::finish(const PlantContinuous& x, const StateTerms& st,
                                                            const PoseTerms& pose,
                                                            const PlantInputs& in) const noexcept {
  const auto& rp = cfg_.robot;
  PlantContinuous dx;
  dx.q = x.qd;
  dx.hysteresis_z = st.dz;
  if (in.actuated) {
    for (int i = 0; i < 3; ++i) {
      const auto iu = static_cast<std::size_t>(i);
      if (state_.faults.burst[iu]) {
        dx.pressure_pa[i] = -x.pressure_pa[i] / 0.005;
      } else {
        dx.pressure_pa[i] = model::valve_pressure_rate(rp.valve, x.pressure_pa[i], in.target_pa[i]) -
                            state_.faults.leak_per_s[iu] * x.pressure_pa[i];
      }
    }
  } else {
    dx.pressure_pa.setZero();
  }
  Vec2 tau = st.tau;
  if (cfg_.subject) tau += in.profile_torque;
  if (effort_on_) tau += model::voluntary_torque(cfg_.subject->effort, in.effort, x.q, x.qd);
  if (state_.external.force_fixed.squaredNorm() > 0.0) {
    tau += pose.point_jacobian(pose.rotate(state_.external.point_moving)).transpose() * state_.external.force_fixed;
  }
  const Vec2 rhs = tau - st.bias;
  const double inv_det = 1.0 / (st.m00 * st.m11 - st.m01 * st.m01);
  dx.qd = Vec2((st.m11 * rhs[0] - st.m01 * rhs[1]) * inv_det, (st.m00 * rhs[1] - st.m01 * rhs[0]) * inv_det);
  return dx;
}

PlantContinuous Plant::derivative(const PlantContinuous& x, const PlantInputs& in, double t) const noexcept {
  (void)t;
  const PoseTerms pose(x.q, in);
  StateTerms st;
  state_terms(x, pose, in.actuated, &st);
  return finish(x, st, pose, in);
}

void Plant::step(const ValveCommand& cmd) noexcept {
  const auto& rp = cfg_.robot;
  const double period = rp.integrator.control_period_s;
  // 1. Valve commands: voltage -> regulated pressure, into each valve's dead-time line.
  for (int i = 0; i < 3; ++i) {
    const auto iu = static_cast<std::size_t>(i);
    double pc = 0.0;
    if (state_.faults.valve_stuck[iu]) {
      pc = state_.last_command_pa[i];
    } else if (!cmd.vent && std::isfinite(cmd.voltage_v[i])) {
      pc = model::valve_pressure_from_voltage(rp.valve, cmd.voltage_v[i]);
      if (rp.effects.valve_accuracy) {
        pc = model::valve_regulated_command(rp.valve, pc, state_.repeat_offset_fs[i], &state_.valve_play_pa[i]);
      }
    } else if (rp.effects.valve_accuracy) {
      // Vented (or a NaN voltage): the regulator exhausts, and its play comes down with its command to zero, so the
      // next command rises from there.
      model::valve_regulated_command(rp.valve, 0.0, state_.repeat_offset_fs[i], &state_.valve_play_pa[i]);
    }
    if (!state_.faults.valve_stuck[iu]) state_.last_command_pa[i] = pc;
    state_.delay[iu].push(pc);
  }
  const double supply = rp.valve.supply_pressure_pa * state_.faults.supply_scale;
  // 2. RK4 sub-steps with the commands held.
  const int n = std::max(1, rp.integrator.substeps);
  const double h = period / n;
  PlantInputs in;
  X x = pack(state_.x);
  for (int k = 0; k < n; ++k) {
    const double t = state_.t_s + k * h;
    for (int i = 0; i < 3; ++i) {
      const auto iu = static_cast<std::size_t>(i);
      const double delay_samples =
          std::max(0.0, model::valve_dead_time(rp.valve, x[4 + i]) / period - static_cast<double>(k) / n);
      in.target_pa[i] = model::valve_target_pressure(rp.valve, state_.delay[iu].delayed(delay_samples), supply);
    }
    if (cfg_.subject) in.profile_torque = model::profile_torque(cfg_.subject->torque, t + 0.5 * h);
    if (effort_on_) in.effort = effort_drive(t + 0.5 * h);
    // The sub-step's start is the RK4 stages' reference pose: its cosines and sines from sincos_inline on the first
    // sub-step, from the previous sub-step's by the angle-addition series on the others (one sub-step apart).
    for (int j = 0; j < 2; ++j) {
      if (k == 0) {
        sincos_inline(x[j], &in.pose_ref_sin[j], &in.pose_ref_cos[j]);
      } else {
        PoseTerms::near_sincos(x[j], in.pose_ref_q[j], in.pose_ref_cos[j], in.pose_ref_sin[j], &in.pose_ref_cos[j],
                               &in.pose_ref_sin[j]);
      }
    }
    in.pose_ref_q = x.segment<2>(0);
    auto f = [&](double tt, const X& xx) { return pack(derivative(unpack(xx), in, tt)); };
    // The first stage of the period at the state update_outputs() last saw: its state terms are already known.
    const bool reuse = k == 0 && first_.valid && first_.burst == state_.faults.burst && first_.x.q == state_.x.q &&
                       first_.x.qd == state_.x.qd && first_.x.pressure_pa == state_.x.pressure_pa &&
                       first_.x.hysteresis_z == state_.x.hysteresis_z;
    const X xn = reuse ? rk4_step_given_k1<10>(f, t, x, h,
                                               pack(finish(state_.x, first_.terms,
                                                           PoseTerms(first_.ct, first_.st, first_.cp, first_.sp), in)))
                       : rk4_step<10>(f, t, x, h);
    if (xn.allFinite()) {
      x = xn;
    } else {
      ++state_.health_nonfinite;
      x.segment<2>(2).setZero();
    }
    for (int i = 0; i < 3; ++i) {
      x[4 + i] = std::max(0.0, x[4 + i]);
      x[7 + i] = std::clamp(x[7 + i], -1.0, 1.0);
    }
  }
  state_.x = unpack(x);
  if (effort_on_ && noise_.on()) {  // the noise of the next period
    const double w0 = state_.effort_rng.normal(), w1 = state_.effort_rng.normal();
    state_.motor_noise_nm = noise_.next(state_.motor_noise_nm, w0, w1);
  }
  ++state_.step;
  // The time of the k-th step is k periods (one rounding), not a sum of periods: a sum drifts below k T by a few
  // ulps, enough to put an event that starts at a whole time (a sensor fault at 3 s) one period late.
  state_.t_s = static_cast<double>(state_.step) * period;
  update_outputs(&in);
}

void Plant::update_outputs(const PlantInputs* pose_ref) noexcept {
  // What the muscles and the subject do at the present state, and what the sensors see (one pass); the state terms
  // are kept as the next period's first RK4 stage.
  const auto& rp = cfg_.robot;
  const PoseTerms pose = pose_ref != nullptr ? PoseTerms(state_.x.q, *pose_ref) : PoseTerms(state_.x.q);
  FirstStage& fs = first_;
  state_terms(state_.x, pose, true, &fs.terms);
  fs.x = state_.x;
  fs.burst = state_.faults.burst;
  fs.ct = pose.ct;
  fs.st = pose.st;
  fs.cp = pose.cp;
  fs.sp = pose.sp;
  fs.valid = true;
  const StateTerms& st = fs.terms;
  SensorTruth& tr = state_.truth;
  state_.muscle_force_n = st.force;
  state_.wire_tension_n = st.tension;
  tr.actuator_m = home_lengths_ - st.l;
  tr.angles_rad = state_.x.q;
  tr.pressure_pa = state_.x.pressure_pa;
  tr.force_n.setZero();
  if (cfg_.subject) {
    state_.human_torque = st.passive + model::profile_torque(cfg_.subject->torque, state_.t_s) + st.tissue_torque;
    if (effort_on_) {
      state_.voluntary_torque =
          model::voluntary_torque(cfg_.subject->effort, effort_drive(state_.t_s), state_.x.q, state_.x.qd);
      state_.human_torque += state_.voluntary_torque;
    }
    if (spasticity_on_) {
      state_.spastic_torque = st.spastic;
      state_.human_torque += st.spastic;
    }
    // The force/torque sensor between platform and footplate, tared with the foot at rest at home: it reads the
    // subject's interaction torque (joint axes) and the tissue force in the moving frame.
    tr.force_n = pose.matrix().transpose() * st.tissue_force;
  } else {
    state_.human_torque.setZero();
  }
  tr.torque_nm = Vec3(state_.human_torque[0], state_.human_torque[1], 0.0);
  tr.supply_pa = rp.valve.supply_pressure_pa * state_.faults.supply_scale;
}

model::EffortDrive Plant::effort_drive(double t) const noexcept {
  const model::Subject& s = *cfg_.subject;
  const control::Reference r = cfg_.patient_path->evaluate(t - s.effort.reaction_delay_s);
  model::EffortDrive d;
  d.target_q = r.q;
  d.target_qd = r.qd;
  d.feedforward_nm = model::effort_feedforward(s.impedance, s.rom, r.q, r.qd, passive_);
  d.noise_nm = state_.motor_noise_nm;
  return d;
}

SensorTruth Plant::truth() const noexcept { return state_.truth; }

void Plant::measure(Measurements* out) noexcept {
  sim::measure(cfg_.robot.sensors, truth(), state_.t_s, state_.step, &state_.sensors, out);
}

double Plant::mechanical_energy() const {
  return model::kinetic_energy(body_, state_.x.q, state_.x.qd) + model::potential_energy(body_, state_.x.q);
}

}  // namespace softankle::sim

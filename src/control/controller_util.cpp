#include "controller_util.hpp"

#include <cmath>

#include "softankle/model/dynamics.hpp"
#include "softankle/model/kinematics.hpp"

namespace softankle::control::detail {

double sanitize_dt(double dt, double fallback, Status* status) noexcept {
  if (dt > 0.0 && dt < 1.0) return dt;
  if (status != nullptr && *status == Status::kOk) *status = Status::kInvalidInput;
  return (fallback > 0.0 && fallback < 1.0) ? fallback : 1e-3;
}

Vec3 contraction_or_ik(const model::RobotParams& m, const Vec3& actuator_m, const Vec2& q,
                       std::uint32_t* flags) noexcept {
  Vec3 kappa = measured_contraction(m.muscle, actuator_m);
  if (kappa.allFinite()) return kappa;
  *flags |= kFlagNonFiniteInput;
  const Vec3 ik = q.allFinite() ? model::actuator_state(m.geometry, m.muscle, q).contraction
                                : Vec3(Vec3::Constant(m.muscle.home_contraction));
  for (int i = 0; i < 3; ++i)
    if (!std::isfinite(kappa[i])) kappa[i] = ik[i];
  return kappa;
}

void fill_from_allocation(const ValveAllocation& a, ControlOutput* out) noexcept {
  out->command.voltage_v = a.voltage_v;
  out->command.vent = false;
  out->tau_achieved = a.tau_achieved;
  out->force_n = a.force_cmd_n;
  out->pressure_cmd_pa = a.pressure_pa;
  out->flags |= a.flags;
}

Status status_from_flags(std::uint32_t flags, Status status) noexcept {
  if (status != Status::kOk) return status;
  constexpr std::uint32_t kLimits = kFlagForceSaturated | kFlagPressureSaturated | kFlagInfeasiblePose;
  return (flags & kLimits) != 0u ? Status::kSaturated : Status::kOk;
}

ControlOutput holding_output(const model::RobotParams& m, const AllocationConfig& cfg,
                             const Measurements& meas) noexcept {
  ControlOutput out;
  const Vec2 q = meas.angles_rad.allFinite() ? meas.angles_rad : Vec2::Zero();
  std::uint32_t flags = kFlagNone;
  const Vec3 kappa = contraction_or_ik(m, meas.actuator_m, q, &flags);
  const Vec2 tau = model::gravity_vector(m.body, q);
  ValveAllocation a;
  torque_to_valves(m, cfg, model::wire_jacobian(m.geometry, q), kappa, tau, &a);
  out.q_hat = q;
  out.tau = tau;
  out.flags = flags;
  fill_from_allocation(a, &out);
  return out;
}

bool finite_reference(const Reference& ref) noexcept {
  return ref.q.allFinite() && ref.qd.allFinite() && ref.qdd.allFinite();
}

bool hold_on_nonfinite(const Measurements& meas, const Reference& ref, double h, const ControlOutput& last,
                       double* held_dt, double* pending_dt, ControlOutput* out) noexcept {
  if (meas.angles_rad.allFinite() && finite_reference(ref)) return false;
  *out = last;
  out->flags |= kFlagNonFiniteInput;
  *held_dt += h;
  *pending_dt += h;
  return true;
}

void pose_model(const model::RobotParams& m, const Vec2& q, const Vec2& qd, PoseModel* out) noexcept {
  const model::PoseTrig pose(q);
  // Wire Jacobian J_ij = u_i^T (dR/dq_j) b'_i, u_i the unit wire direction.
  model::wire_lengths_and_jacobian(m.geometry, pose, nullptr, &out->J);
  const double ct = pose.ct, st = pose.st;
  // M = E^T I E, E = [[1, 0], [0, ct], [0, -st]]; dM/dtheta = dE^T I E + E^T I dE, dE = [[0, 0], [0, -st], [0, -ct]].
  Eigen::Matrix<double, 3, 2> E, dE;
  E << 1.0, 0.0, 0.0, ct, 0.0, -st;
  dE << 0.0, 0.0, 0.0, -st, 0.0, -ct;
  const Mat3& I = m.body.inertia_O;
  out->M = E.transpose() * I * E;
  const Mat2 A = dE.transpose() * I * E;
  const Mat2 D = A + A.transpose();
  const Mat2 C = model::coriolis_from_mass_derivative(D, qd);  // M depends on theta only
  // G = dV/dq, V = -m g^T R r'_c with g = [0, 0, -9.81]: G_j = m 9.81 (dR/dq_j r'_c)_z.
  const double mg = m.body.mass_kg * kGravity;
  const model::PoseTrig::Rotated rc = pose.rotate(m.body.com);
  const Vec2 G(mg * rc.dRt_b.z(), mg * rc.dRp_b.z());
  out->c_qd_plus_g = C * qd + G;
}

}  // namespace softankle::control::detail

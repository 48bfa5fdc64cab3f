#pragma once
// Kinematics of the 2-DOF platform (docs/model.md sections 1-3): orientation, wire lengths (inverse kinematics),
// the analytic wire Jacobian, forward kinematics from three actuator positions, and the tension-feasible workspace.
#include <cstddef>
#include <cstdint>
#include <functional>
#include <vector>

#include "softankle/core/fastmath.hpp"
#include "softankle/core/types.hpp"
#include "softankle/model/params.hpp"

namespace softankle::model {

/// The sines and cosines of a pose and R(q) applied to moving-frame vectors, with its two partial derivatives.
///   R = [cp, sp st, sp ct; 0, ct, -st; -sp, cp st, cp ct]   (rotation(): R_y(phi) R_x(theta))
/// For a moving-frame vector b, with w = st b_y + ct b_z, v = ct b_y - st b_z, A = cp b_x + sp w, B = cp w - sp b_x:
///   R b = (A, v, B),   dR/dtheta b = (sp v, -w, cp v),   dR/dphi b = (B, 0, -A),
/// 8 products against 27 for each matrix-vector product. The sines and cosines are sincos_inline's (core/fastmath.hpp),
/// which every kinematic function of this header uses, so that the plant, the controllers and the supervisor see the
/// same pose for the same angles.
struct PoseTrig {
  double ct = 1.0, st = 0.0, cp = 1.0, sp = 0.0;
  PoseTrig() = default;
  PoseTrig(double c_theta, double s_theta, double c_phi, double s_phi) noexcept
      : ct(c_theta), st(s_theta), cp(c_phi), sp(s_phi) {}
  explicit PoseTrig(const Vec2& q) noexcept {
    sincos_inline(q[0], &st, &ct);
    sincos_inline(q[1], &sp, &cp);
  }
  struct Rotated {
    Vec3 Rb, dRt_b, dRp_b;  ///< R b, dR/dtheta b, dR/dphi b
  };
  Rotated rotate(const Vec3& b) const noexcept {
    const double w = st * b.y() + ct * b.z(), v = ct * b.y() - st * b.z();
    const double A = cp * b.x() + sp * w, B = cp * w - sp * b.x();
    return {Vec3(A, v, B), Vec3(sp * v, -w, cp * v), Vec3(B, 0.0, -A)};
  }
  Mat3 matrix() const noexcept {
    Mat3 R;
    R << cp, sp * st, sp * ct, 0.0, ct, -st, -sp, cp * st, cp * ct;
    return R;
  }
  /// d(R b)/dq of a rotated vector: the point Jacobian of b.
  static Mat32 point_jacobian(const Rotated& r) noexcept {
    Mat32 J;
    J.col(0) = r.dRt_b;
    J.col(1) = r.dRp_b;
    return J;
  }
};

/// Wire lengths and Jacobian of a pose whose trigonometry is known (either output may be null). Inline: the
/// controllers, the supervisor's forward kinematics and the loop's record call it every period.
inline void wire_lengths_and_jacobian(const Geometry& g, const PoseTrig& pose, Vec3* lengths, Mat32* jacobian) noexcept {
  for (int i = 0; i < 3; ++i) {
    const auto iu = static_cast<std::size_t>(i);
    const PoseTrig::Rotated r = pose.rotate(g.b_moving[iu]);
    const Vec3 L = r.Rb + g.P - g.B_fixed[iu];
    const double l = L.norm();
    if (lengths != nullptr) (*lengths)[i] = l;
    if (jacobian != nullptr) {
      const Vec3 u = L * (1.0 / l);
      (*jacobian)(i, 0) = u.dot(r.dRt_b);
      (*jacobian)(i, 1) = u.dot(r.dRp_b);
    }
  }
}

/// R(q) = Ry(phi) Rx(theta), paper eq. (1).
Mat3 rotation(const Vec2& q);
/// dR/dtheta and dR/dphi.
void rotation_derivatives(const Vec2& q, Mat3* dR_dtheta, Mat3* dR_dphi);
/// E(q): body angular velocity omega' = E q_dot, moving frame. E = [[1,0],[0,cos th],[0,-sin th]].
Eigen::Matrix<double, 3, 2> angular_velocity_map(const Vec2& q);

/// Wire lengths l_i = |R b'_i + P - B_i| [m], paper eq. (2).
Vec3 wire_lengths(const Geometry& g, const Vec2& q);
/// Analytic wire Jacobian J_ij = d l_i / d q_j [m/rad].
Mat32 wire_jacobian(const Geometry& g, const Vec2& q);
/// Wire lengths and Jacobian in one pass.
void wire_lengths_and_jacobian(const Geometry& g, const Vec2& q, Vec3* lengths, Mat32* jacobian);

/// Muscle-side quantities of one pose. Inextensible wires: L_i = L_home + (l_i - l_home,i).
struct ActuatorState {
  Vec3 wire_length_m;    ///< l_i [m]
  Vec3 actuator_m;       ///< x_i = L_home - L_i, positive when the muscle contracts [m]
  Vec3 contraction;      ///< kappa_i = (L_n - L_i)/L_n [-]
};
ActuatorState actuator_state(const Geometry& g, const MuscleParams& m, const Vec2& q);
/// Inverse kinematics of n poses at once, into arrays the caller owns (row-major; the units of `softankle ik --json`):
/// for pose i = (q[2i], q[2i+1]) [rad], its wire lengths [m] (3 per pose), actuator positions [mm] (3), contractions
/// [%] (3), wire Jacobian [m/rad] (3 x 2) and whether it is tension-feasible. One pass of
/// wire_lengths_and_jacobian() per pose; the values are those of actuator_state(), wire_jacobian() and
/// tension_feasible(), bit for bit. Allocation-free.
void inverse_kinematics_rows(const Geometry& g, const MuscleParams& m, const double* q, std::size_t n,
                             double* length_m, double* actuator_mm, double* contraction_pct, double* jacobian,
                             bool* feasible) noexcept;

/// Actuator positions x_i [m] from wire lengths.
Vec3 actuator_from_lengths(const Geometry& g, const Vec3& lengths);
/// Contractions kappa_i from wire lengths.
Vec3 contraction_from_lengths(const Geometry& g, const MuscleParams& m, const Vec3& lengths);
/// Wire lengths at the home pose q = 0 [m].
Vec3 home_lengths(const Geometry& g);

/// Result of forward kinematics.
struct FkResult {
  Vec2 q = Vec2::Zero();       ///< [rad]
  double residual_m = 0.0;     ///< norm of the length residual at the solution [m]
  int iterations = 0;
  bool converged = false;
};
struct FkOptions {
  int max_iterations = 30;
  double tolerance_m = 1e-10;       ///< stop when the step in length-space is below this
  double max_residual_m = 1e-4;     ///< a solution with a larger residual is reported unreachable
  Vec2 initial_guess = Vec2::Zero();
};
/// Forward kinematics from three actuator positions x_i [m]: Gauss-Newton (damped) on the least-squares length
/// residual. Allocation-free. `converged` is false when the residual stays above max_residual_m.
FkResult forward_kinematics(const Geometry& g, const Vec3& actuator_m, const FkOptions& opt = {});
/// The same with the home lengths given (home_lengths(g), for a caller that solves every period).
FkResult forward_kinematics(const Geometry& g, const Vec3& home_lengths_m, const Vec3& actuator_m,
                            const FkOptions& opt);

/// A unit vector n with J^T n = 0 (the internal force direction), sign chosen so that sum(n) > 0.
Vec3 null_vector(const Mat32& J);
/// Tension-feasible: all components of the null vector of J^T share a sign (pull-only muscles can hold any
/// torque with positive tensions). `margin` is the smallest |n_i| (0 on the boundary).
bool tension_feasible(const Geometry& g, const Vec2& q, double* margin = nullptr);

struct WorkspacePoint {
  Vec2 q;
  bool feasible;
  double margin;  ///< min_i n_i of the unit null vector (negative where infeasible)
};
/// The most poses workspace_grid() computes: 2001 x 2001, a half-width of at most 1000 steps (about 2 s of
/// computing; e.g. +-30 deg at 0.03 deg, +-10 deg at 0.01 deg).
inline constexpr std::uint64_t kMaxWorkspaceGridPoints = 2001ull * 2001ull;
/// Poses of the grid over [-range, range]^2 with the given step: (2n + 1)^2 with n = floor(range / step), computed
/// in 64 bits and saturating at UINT64_MAX (a step of 1e-8 deg over 30 deg is 9e19 poses, not 1); 0 unless
/// range >= 0 and step > 0 are finite.
std::uint64_t workspace_grid_points(double range_rad, double step_rad) noexcept;
/// Grid over [-range, range]^2 with the given step [rad], theta outer. Throws std::invalid_argument unless the grid
/// has 1 to kMaxWorkspaceGridPoints poses. `progress` (if set) gets the fraction done after each row of theta.
std::vector<WorkspacePoint> workspace_grid(const Geometry& g, double range_rad, double step_rad,
                                           const std::function<void(double)>& progress = nullptr);

}  // namespace softankle::model

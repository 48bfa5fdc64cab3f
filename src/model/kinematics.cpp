#include "softankle/model/kinematics.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

namespace softankle::model {

namespace {
// R(θ, φ) = R_y(φ) R_x(θ) and its two partial derivatives as matrices, from PoseTrig's sines and cosines.
using Trig = PoseTrig;

inline Mat3 rotation_of(const Trig& c) { return c.matrix(); }

inline Mat3 d_rotation_d_theta(const Trig& c) {
  Mat3 d;
  d << 0.0, c.sp * c.ct, -c.sp * c.st,  //
      0.0, -c.st, -c.ct,                //
      0.0, c.cp * c.ct, -c.cp * c.st;
  return d;
}

inline Mat3 d_rotation_d_phi(const Trig& c) {
  Mat3 d;
  d << -c.sp, c.cp * c.st, c.cp * c.ct,  //
      0.0, 0.0, 0.0,                     //
      -c.cp, -c.sp * c.st, -c.sp * c.ct;
  return d;
}
}  // namespace

Mat3 rotation(const Vec2& q) { return rotation_of(Trig(q)); }

void rotation_derivatives(const Vec2& q, Mat3* dR_dtheta, Mat3* dR_dphi) {
  const Trig c(q);
  if (dR_dtheta != nullptr) *dR_dtheta = d_rotation_d_theta(c);
  if (dR_dphi != nullptr) *dR_dphi = d_rotation_d_phi(c);
}

Eigen::Matrix<double, 3, 2> angular_velocity_map(const Vec2& q) {
  const Trig c(q);
  Eigen::Matrix<double, 3, 2> E;
  E << 1.0, 0.0,  //
      0.0, c.ct,  //
      0.0, -c.st;
  return E;
}

void wire_lengths_and_jacobian(const Geometry& g, const Vec2& q, Vec3* lengths, Mat32* jacobian) {
  wire_lengths_and_jacobian(g, PoseTrig(q), lengths, jacobian);
}

Vec3 wire_lengths(const Geometry& g, const Vec2& q) {
  Vec3 l;
  wire_lengths_and_jacobian(g, q, &l, nullptr);
  return l;
}

Mat32 wire_jacobian(const Geometry& g, const Vec2& q) {
  Mat32 J;
  wire_lengths_and_jacobian(g, q, nullptr, &J);
  return J;
}

Vec3 home_lengths(const Geometry& g) { return wire_lengths(g, Vec2::Zero()); }

Vec3 actuator_from_lengths(const Geometry& g, const Vec3& lengths) {
  // x_i = L_home - L_i = -(l_i - l_home,i)
  return home_lengths(g) - lengths;
}

Vec3 contraction_from_lengths(const Geometry& g, const MuscleParams& m, const Vec3& lengths) {
  // L_i = L_home + (l_i - l_home,i), L_home = L_n (1 - kappa_home); kappa_i = (L_n - L_i) / L_n
  const Vec3 dl = lengths - home_lengths(g);
  return (Vec3::Constant(m.home_contraction) - dl / m.nominal_length_m);
}

ActuatorState actuator_state(const Geometry& g, const MuscleParams& m, const Vec2& q) {
  ActuatorState s;
  s.wire_length_m = wire_lengths(g, q);
  s.actuator_m = actuator_from_lengths(g, s.wire_length_m);
  s.contraction = contraction_from_lengths(g, m, s.wire_length_m);
  return s;
}

FkResult forward_kinematics(const Geometry& g, const Vec3& actuator_m, const FkOptions& opt) {
  return forward_kinematics(g, home_lengths(g), actuator_m, opt);
}

FkResult forward_kinematics(const Geometry& g, const Vec3& home_lengths_m, const Vec3& actuator_m,
                            const FkOptions& opt) {
  FkResult r;
  const Vec3 target = home_lengths_m - actuator_m;
  Vec2 q = opt.initial_guess;
  Vec3 l;
  Mat32 J;
  double residual = 0.0;
  for (int it = 1; it <= opt.max_iterations; ++it) {
    wire_lengths_and_jacobian(g, q, &l, &J);
    const Vec3 res = l - target;
    residual = res.norm();
    r.iterations = it;
    if (!std::isfinite(residual)) break;
    // Gauss-Newton step with a small Levenberg damping for robustness far from the solution: the 2x2 normal
    // equations (symmetric positive definite with the damping) solved in closed form.
    const double a = J.col(0).squaredNorm() + 1e-12, b = J.col(0).dot(J.col(1)), c = J.col(1).squaredNorm() + 1e-12;
    const Vec2 grad = J.transpose() * res;
    const double det = a * c - b * b;
    Vec2 dq(-(c * grad[0] - b * grad[1]) / det, -(a * grad[1] - b * grad[0]) / det);
    if (!dq.allFinite()) break;
    // Limit a step to 0.2 rad so that a far start cannot jump across the branch.
    const double n = dq.norm();
    if (n > 0.2) dq *= 0.2 / n;
    q += dq;
    const Vec3 change = J * dq;
    if (change.norm() < opt.tolerance_m) {
      // Converged: the residual after this step is res + J dq to second order in a step below the tolerance.
      residual = (res + change).norm();
      break;
    }
  }
  r.q = q;
  r.residual_m = residual;
  r.converged = std::isfinite(residual) && residual <= opt.max_residual_m && q.allFinite();
  return r;
}

Vec3 null_vector(const Mat32& J) {
  // The null space of J^T (2x3) is spanned by the cross product of J's two columns.
  Vec3 n = J.col(0).cross(J.col(1));
  const double norm = n.norm();
  if (norm > 0.0) n /= norm;
  if (n.sum() < 0.0) n = -n;
  return n;
}

void inverse_kinematics_rows(const Geometry& g, const MuscleParams& m, const double* q, std::size_t n,
                             double* length_m, double* actuator_mm, double* contraction_pct, double* jacobian,
                             bool* feasible) noexcept {
  for (std::size_t i = 0; i < n; ++i) {
    const Vec2 qi(q[2 * i], q[2 * i + 1]);
    Vec3 len;
    Mat32 J;
    wire_lengths_and_jacobian(g, qi, &len, &J);
    const Vec3 x = actuator_from_lengths(g, len);
    const Vec3 kappa = contraction_from_lengths(g, m, len);
    for (int k = 0; k < 3; ++k) {
      length_m[3 * i + k] = len[k];
      actuator_mm[3 * i + k] = x[k] * 1e3;
      contraction_pct[3 * i + k] = kappa[k] * 100;
      jacobian[6 * i + 2 * k] = J(k, 0);
      jacobian[6 * i + 2 * k + 1] = J(k, 1);
    }
    feasible[i] = null_vector(J).minCoeff() > 0.0;  // tension_feasible() of the same Jacobian
  }
}

bool tension_feasible(const Geometry& g, const Vec2& q, double* margin) {
  const Vec3 n = null_vector(wire_jacobian(g, q));
  const double m = n.minCoeff();
  if (margin != nullptr) *margin = m;
  return m > 0.0;
}

namespace {
/// n = floor(range / step) of the grid, in 64 bits; -1 for arguments that make no grid, INT64_MAX past 2^62.
std::int64_t half_steps(double range_rad, double step_rad) noexcept {
  if (!(std::isfinite(range_rad) && range_rad >= 0.0 && std::isfinite(step_rad) && step_rad > 0.0)) return -1;
  const double n = std::floor(range_rad / step_rad + 1e-9);
  if (!(n < 4.6e18)) return std::numeric_limits<std::int64_t>::max();
  return static_cast<std::int64_t>(n);
}
}  // namespace

std::uint64_t workspace_grid_points(double range_rad, double step_rad) noexcept {
  const std::int64_t n = half_steps(range_rad, step_rad);
  if (n < 0) return 0;
  if (n >= (std::int64_t{1} << 31) - 1) return std::numeric_limits<std::uint64_t>::max();  // (2n + 1)^2 > 2^64
  const auto side = static_cast<std::uint64_t>(2 * n + 1);
  return side * side;
}

std::vector<WorkspacePoint> workspace_grid(const Geometry& g, double range_rad, double step_rad,
                                           const std::function<void(double)>& progress) {
  const std::uint64_t count = workspace_grid_points(range_rad, step_rad);
  if (count == 0 || count > kMaxWorkspaceGridPoints) {
    throw std::invalid_argument("workspace grid of " + std::to_string(count) + " poses (half-width " +
                                std::to_string(range_rad) + " rad, step " + std::to_string(step_rad) +
                                " rad): accepted 1 to " + std::to_string(kMaxWorkspaceGridPoints));
  }
  const std::int64_t n = half_steps(range_rad, step_rad);
  std::vector<WorkspacePoint> pts;
  pts.reserve(static_cast<std::size_t>(count));
  for (std::int64_t i = -n; i <= n; ++i) {
    for (std::int64_t j = -n; j <= n; ++j) {
      const Vec2 q(static_cast<double>(i) * step_rad, static_cast<double>(j) * step_rad);
      double m = 0.0;
      const bool f = tension_feasible(g, q, &m);
      pts.push_back({q, f, m});
    }
    if (progress) progress(static_cast<double>(i + n + 1) / static_cast<double>(2 * n + 1));
  }
  return pts;
}

}  // namespace softankle::model

#include "softankle/model/dynamics.hpp"

#include <Eigen/Dense>
#include <cmath>

#include "softankle/model/kinematics.hpp"

namespace softankle::model {

namespace {
Eigen::Matrix<double, 3, 2> dE_dtheta(const Vec2& q) {
  const PoseTrig c(q);  // the sines of every kinematic function (kinematics.hpp)
  Eigen::Matrix<double, 3, 2> dE;
  dE << 0.0, 0.0,  //
      0.0, -c.st,  //
      0.0, -c.ct;
  return dE;
}
const Vec3 kG(0.0, 0.0, -kGravity);
}  // namespace

Mat2 mass_matrix(const RigidBody& b, const Vec2& q) {
  const auto E = angular_velocity_map(q);
  return E.transpose() * b.inertia_O * E;
}

Mat2 mass_matrix_derivative(const RigidBody& b, const Vec2& q) {
  const auto E = angular_velocity_map(q);
  const auto dE = dE_dtheta(q);
  const Mat2 A = dE.transpose() * b.inertia_O * E;
  return A + A.transpose();
}

Mat2 coriolis_from_mass_derivative(const Mat2& D, const Vec2& qd) noexcept {
  // dM/dq_0 = D, dM/dq_1 = 0.
  Mat2 C = Mat2::Zero();
  for (int i = 0; i < 2; ++i) {
    for (int j = 0; j < 2; ++j) {
      double c = 0.0;
      for (int k = 0; k < 2; ++k) {
        const double dMij_k = (k == 0) ? D(i, j) : 0.0;
        const double dMik_j = (j == 0) ? D(i, k) : 0.0;
        const double dMjk_i = (i == 0) ? D(j, k) : 0.0;
        c += 0.5 * (dMij_k + dMik_j - dMjk_i) * qd[k];
      }
      C(i, j) = c;
    }
  }
  return C;
}

Mat2 coriolis_matrix(const RigidBody& b, const Vec2& q, const Vec2& qd) {
  // Christoffel symbols of the first kind; M depends on theta (q_0) only.
  return coriolis_from_mass_derivative(mass_matrix_derivative(b, q), qd);
}

double potential_energy(const RigidBody& b, const Vec2& q) {
  // V = -m g^T (P + R r'_c); the constant P is dropped.
  return -b.mass_kg * kG.dot(rotation(q) * b.com);
}

Vec2 gravity_vector(const RigidBody& b, const Vec2& q) {
  Mat3 dRt, dRp;
  rotation_derivatives(q, &dRt, &dRp);
  return Vec2(-b.mass_kg * kG.dot(dRt * b.com), -b.mass_kg * kG.dot(dRp * b.com));
}

double kinetic_energy(const RigidBody& b, const Vec2& q, const Vec2& qd) {
  return 0.5 * qd.dot(mass_matrix(b, q) * qd);
}

DynamicsTerms dynamics_terms(const RigidBody& b, const Vec2& q, const Vec2& qd) {
  return {mass_matrix(b, q), coriolis_matrix(b, q, qd), gravity_vector(b, q)};
}

Vec2 forward_dynamics(const RigidBody& b, const Vec2& q, const Vec2& qd, const Vec2& tau) {
  const DynamicsTerms d = dynamics_terms(b, q, qd);
  return d.M.ldlt().solve(tau - d.C * qd - d.G);
}

Vec2 wire_torque(const Mat32& J, const Vec3& tensions_n) { return -J.transpose() * tensions_n; }

Mat32 point_jacobian(const Vec2& q, const Vec3& r_moving) {
  Mat3 dRt, dRp;
  rotation_derivatives(q, &dRt, &dRp);
  Mat32 Jp;
  Jp.col(0) = dRt * r_moving;
  Jp.col(1) = dRp * r_moving;
  return Jp;
}

Vec2 point_force_torque(const Vec2& q, const Vec3& r_moving, const Vec3& f_fixed) {
  return point_jacobian(q, r_moving).transpose() * f_fixed;
}

Mat3 inertia_about_origin(double mass, const Vec3& com, const Mat3& inertia_com) {
  // Parallel axes: I_O = I_c + m (|c|^2 1 - c c^T).
  return inertia_com + mass * (com.squaredNorm() * Mat3::Identity() - com * com.transpose());
}

RigidBody combine(const RigidBody& a, const RigidBody& b) {
  RigidBody c;
  c.mass_kg = a.mass_kg + b.mass_kg;
  c.com = (c.mass_kg > 0.0) ? Vec3((a.mass_kg * a.com + b.mass_kg * b.com) / c.mass_kg) : Vec3::Zero();
  c.inertia_O = a.inertia_O + b.inertia_O;
  return c;
}

}  // namespace softankle::model

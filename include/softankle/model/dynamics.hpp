#pragma once
// Rigid-body dynamics of the moving assembly about O' (docs/model.md section 5):
//   M(q) qdd + C(q, qd) qd + G(q) = tau
// with M = E^T I'_O E for a general (full, symmetric) inertia tensor, C from the Christoffel symbols of M
// (so that Mdot - 2C is skew-symmetric) and G = dV/dq, V = -m g^T R r'_c.
#include "softankle/core/types.hpp"
#include "softankle/model/params.hpp"

namespace softankle::model {

Mat2 mass_matrix(const RigidBody& b, const Vec2& q);
/// dM/dtheta (M depends on theta only).
Mat2 mass_matrix_derivative(const RigidBody& b, const Vec2& q);
Mat2 coriolis_matrix(const RigidBody& b, const Vec2& q, const Vec2& qd);
/// C from the Christoffel symbols of the first kind, C_ij = sum_k (dM_ij/dq_k + dM_ik/dq_j - dM_jk/dq_i) qd_k / 2,
/// for an M that depends on theta only, given D = dM/dtheta (coriolis_matrix is this with D of the body).
Mat2 coriolis_from_mass_derivative(const Mat2& D, const Vec2& qd) noexcept;
Vec2 gravity_vector(const RigidBody& b, const Vec2& q);
/// Kinetic + potential energy [J] (potential zero at the origin of the fixed frame's height of O').
double kinetic_energy(const RigidBody& b, const Vec2& q, const Vec2& qd);
double potential_energy(const RigidBody& b, const Vec2& q);

struct DynamicsTerms {
  Mat2 M;
  Mat2 C;
  Vec2 G;
};
DynamicsTerms dynamics_terms(const RigidBody& b, const Vec2& q, const Vec2& qd);
/// qdd = M^{-1} (tau - C qd - G).
Vec2 forward_dynamics(const RigidBody& b, const Vec2& q, const Vec2& qd, const Vec2& tau);

/// Generalised torque of the wires: tau_w = -J^T F (F >= 0 pulls b_i toward B_i).
Vec2 wire_torque(const Mat32& J, const Vec3& tensions_n);
/// Generalised torque of a force f (fixed frame) [N] at a point r' of the platform (moving frame) [m]:
/// tau = (d(R r')/dq)^T f.
Vec2 point_force_torque(const Vec2& q, const Vec3& r_moving, const Vec3& f_fixed);
/// Jacobian d(R r')/dq of a platform point's position (fixed frame), 3x2.
Mat32 point_jacobian(const Vec2& q, const Vec3& r_moving);

/// Mass properties of two bodies rigidly joined (both about O', moving frame).
RigidBody combine(const RigidBody& a, const RigidBody& b);
/// A body's inertia about O' from its mass, centre of mass and inertia about its centre of mass (parallel axes).
Mat3 inertia_about_origin(double mass, const Vec3& com, const Mat3& inertia_com);

}  // namespace softankle::model

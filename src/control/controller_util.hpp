#pragma once
// Internal (not installed): pieces every controller of this folder shares.
#include <cstdint>

#include "softankle/control/allocation.hpp"
#include "softankle/control/controller.hpp"
#include "softankle/core/measurements.hpp"
#include "softankle/model/params.hpp"

namespace softankle::control::detail {

/// The measured period if it is positive and below 1 s, else `fallback` (the nominal period) and kInvalidInput.
double sanitize_dt(double dt, double fallback, Status* status) noexcept;

/// Contractions from the displacement transducers; where a reading is non-finite, the inverse kinematics of the
/// measured angles q instead (and kFlagNonFiniteInput in *flags).
Vec3 contraction_or_ik(const model::RobotParams& m, const Vec3& actuator_m, const Vec2& q,
                       std::uint32_t* flags) noexcept;

/// Copies an allocation into the output's command and diagnostics fields.
void fill_from_allocation(const ValveAllocation& a, ControlOutput* out) noexcept;

/// kSaturated for any force/pressure/pose limit, kOk otherwise (a worse status passed in is kept).
Status status_from_flags(std::uint32_t flags, Status status) noexcept;

/// A safe output to hold before the first good step and over non-finite samples: pretension plus the nominal
/// gravity torque at the measured pose (at home if the angles are non-finite).
ControlOutput holding_output(const model::RobotParams& m, const AllocationConfig& cfg,
                             const Measurements& meas) noexcept;

/// True when every field the controllers read (angles, reference) is finite.
bool finite_reference(const Reference& ref) noexcept;

/// Every controller's first check: with a non-finite angle or reference, *out is the last output flagged
/// kFlagNonFiniteInput, and the period h is banked in *held_dt and in the rate estimator's *pending_dt for the next
/// good step. Returns true when the step is held so (the caller returns Status::kNonFinite).
bool hold_on_nonfinite(const Measurements& meas, const Reference& ref, double h, const ControlOutput& last,
                       double* held_dt, double* pending_dt, ControlOutput* out) noexcept;

/// The nominal model's terms at one pose, from one sin/cos per angle (the model's functions evaluate them
/// several times): M(q), C(q, q') q' + G(q) and the wire Jacobian J(q). Equal to model::mass_matrix,
/// coriolis_matrix, gravity_vector and wire_jacobian (checked in the tests).
struct PoseModel {
  Mat2 M;
  Vec2 c_qd_plus_g;
  Mat32 J;
};
void pose_model(const model::RobotParams& m, const Vec2& q, const Vec2& qd, PoseModel* out) noexcept;

}  // namespace softankle::control::detail

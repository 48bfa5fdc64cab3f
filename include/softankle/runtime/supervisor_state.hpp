#pragma once
// The state of the supervisor's rule families (supervisor_rules.hpp): what each family keeps from one period to the
// next, in fixed-size members of the Supervisor. Nothing here allocates.
#include <cstdint>

#include "softankle/core/types.hpp"

namespace softankle::runtime {
enum class FaultCode : std::uint8_t;  // supervisor.hpp
}  // namespace softankle::runtime

namespace softankle::runtime::detail {

class RuleSink;  // supervisor_rules.hpp

/// One rule's trip: the rule, the signal that tripped it, its value and the limit it broke.
struct Trip {
  FaultCode code{};  // kNone
  const char* signal = "";
  double value = 0.0;
  double limit = 0.0;
};

/// The angle limits: the range of motion shrunk by the margin [rad].
struct AngleLimits {
  Vec2 lo = Vec2::Zero(), hi = Vec2::Zero();
};

/// The channels of the stuck rule (theta, phi, x1..x3, p1..p3, torque_x, torque_y) and their witnesses.
inline constexpr int kStuckChannels = 10;
struct StuckState {
  double value[kStuckChannels] = {};    ///< the channel's last reading
  double witness[kStuckChannels] = {};  ///< its witness when that reading came
  int count[kStuckChannels] = {};       ///< samples the reading has been bit-identical for (up to stuck_min_cycles)
  /// The transducers' witness is the IK of the goniometer angles: the angles when their reading came (the IK is
  /// computed only when a reading has been bit-identical long enough to be compared).
  Vec2 ik_pose[3] = {Vec2::Zero(), Vec2::Zero(), Vec2::Zero()};
};

/// The nominal muscle law at a frame's measured contractions, F_i = max(0, slope_i p + offset_i) before the force
/// scale (model::muscle_affine): computed once per frame for the force rule and the output's force cap.
struct MeasuredMuscleLaw {
  Vec3 slope = Vec3::Zero();   ///< [N/Pa]
  Vec3 offset = Vec3::Zero();  ///< [N]
};

/// The goniometers against FK: samples in a row that disagreed (or FK failed), and the low-passed residual.
struct FkAgreement {
  int bad_count = 0;
  Vec2 drift = Vec2::Zero();
  double filter_elapsed_s = -1.0;  ///< the elapsed time the drift filter's gain was last computed for
  double filter_gain = 0.0;        ///< 1 - exp(-elapsed / drift_time_constant_s) at that time
};

/// The fresh angles of the last kMaxWindow samples, for the speed.
struct VelocityWindow {
  static constexpr int kMaxWindow = 64;
  Vec2 q[kMaxWindow + 1];
  double t[kMaxWindow + 1] = {};
  int head = 0, count = 0;
  /// Empty, or holding the one sample (q0, t0).
  void restart() noexcept;
  void restart(const Vec2& q0, double t0) noexcept;
};

/// Persistence of the muscle rules.
struct MuscleState {
  int pressure_count = 0, force_count = 0, supply_count = 0;
  double residual_time[3] = {0.0, 0.0, 0.0};
};

/// The timers of the rules on the controller's use of the platform.
struct ControllerUseState {
  double disturbance_time = 0.0, tracking_time = 0.0;
};

}  // namespace softankle::runtime::detail

#pragma once
// The supervisor's rules by family (src/runtime/supervisor_rules.cpp): each family is one noexcept function of what
// it reads, the configuration and the family's own state, and reports its trips, the bits of its active rules and
// its headroom to a RuleSink. Supervisor::check (supervisor.hpp) calls them in the order of the rule table of
// docs/safety.md (the first trip latches). This header is the supervisor's and its tests' (tests/runtime/
// supervisor_rules_test.cpp); a controller or a loop uses Supervisor. Nothing here allocates.
#include <cstdint>

#include "softankle/model/kinematics.hpp"
#include "softankle/runtime/supervisor.hpp"
#include "softankle/runtime/supervisor_state.hpp"

namespace softankle::runtime::detail {

/// Where the rules of one period report: the first trip (later ones do not replace it), fault_bit() of every rule
/// whose condition holds, and each rule's largest value / limit (a non-finite ratio counts as 1e300).
class RuleSink {
 public:
  RuleSink(Trip* first, std::uint32_t* active, double* peak_ratio) noexcept
      : first_(first), active_(active), peak_ratio_(peak_ratio) {}
  void raise(FaultCode code, const char* signal, double value, double limit) noexcept;
  void note(FaultCode code, double ratio) noexcept;
  void mark(FaultCode code) noexcept { *active_ |= fault_bit(code); }

 private:
  Trip* first_;
  std::uint32_t* active_;
  double* peak_ratio_;  // [kFaultCodeCount]
};

/// A RuleSink with storage of its own: what one family reported (for the tests).
struct RuleVerdict {
  Trip first;
  std::uint32_t active = 0;
  double peak_ratio[kFaultCodeCount] = {};
  RuleSink sink() noexcept { return RuleSink(&first, &active, peak_ratio); }
  bool quiet() const noexcept { return first.code == FaultCode::kNone && active == 0; }
};

bool finite_measurement(const Measurements& m) noexcept;

// ---- the inputs ---------------------------------------------------------------------------------------------------

struct InputValidity {
  bool measurement_finite = false;
  bool reference_finite = false;
};
/// estop, timing (t_s not finite, dt not > 0), nonfinite-measurement, -reference, -command, record-failure.
InputValidity input_rules(const SupervisorInput& in, RuleSink& sink) noexcept;

/// comm-watchdog: more than comm_max_lost_cycles frames in a row not fresh (stale_count, this one counted), or the
/// I/O layer's lost_cycles above it.
void comm_rules(const SupervisorConfig& cfg, bool fresh, int stale_count, std::uint32_t lost_cycles,
                RuleSink& sink) noexcept;

/// loop-overrun: one period >= stall_s, or overrun_cycles periods in a row > overrun_factor periods. Nothing when
/// dt_s is not > 0 (that is input_rules' timing).
void overrun_rules(const SupervisorConfig& cfg, double dt_s, int* overrun_count, RuleSink& sink) noexcept;

/// reference-limit: a finite reference outside the angle limits, or faster than reference_speed_limit_rad_s.
void reference_rules(const SupervisorConfig& cfg, const AngleLimits& lim, const control::Reference& ref,
                     RuleSink& sink) noexcept;

// ---- a fresh, finite frame ------------------------------------------------------------------------------------------

/// sensor-spike: a jump from the last fresh frame larger than allowance + rate x elapsed (goniometers, transducers,
/// pressures when monitored).
void spike_rules(const SupervisorConfig& cfg, const Measurements& m, const Measurements& last, double elapsed,
                 RuleSink& sink) noexcept;

/// Each channel's reading and witness: the goniometers' FK angles, the pressures' valve model, the F/T torques' angle
/// of their axis. The transducers' witness is the IK of a pose (StuckState::ik_pose); their slots are 0 here.
void stuck_channels(const Measurements& m, const Vec2& fk_q, const Vec3& p_model, double values[kStuckChannels],
                    double witness[kStuckChannels]) noexcept;
/// Starts every channel at a reading and its witness (count 0), the transducers' at the IK of ik_pose.
void restart_stuck(const double values[kStuckChannels], const double witness[kStuckChannels], const Vec2& ik_pose,
                   StuckState* st) noexcept;
/// sensor-stuck: a reading bit-identical for stuck_min_cycles samples while its witness moved by more than the
/// channel's threshold (the goniometers' witness only while FK converges; the transducers' is the IK of ik_pose,
/// the goniometer angles, from home_lengths, computed only for a transducer that is compared).
void stuck_rules(const SupervisorConfig& cfg, const double values[kStuckChannels],
                 const double witness[kStuckChannels], const Vec2& ik_pose, const Vec3& home_lengths, bool fk_ok,
                 StuckState* st, RuleSink& sink) noexcept;

/// fk-disagreement (|q - FK| beyond fk_disagreement_rad, or FK not converged, for fk_disagreement_cycles samples)
/// and sensor-drift (the residual low-passed with drift_time_constant_s beyond drift_limit_rad).
void fk_rules(const SupervisorConfig& cfg, const model::FkResult& fk, const Vec2& angles, double elapsed,
              FkAgreement* st, RuleSink& sink) noexcept;

/// angle-limit: a goniometer angle, or the FK angle when FK converged, outside the limits.
void angle_rules(const AngleLimits& lim, const Vec2& angles, bool fk_ok, const Vec2& fk_q, RuleSink& sink) noexcept;

/// velocity-limit: |q_k - q_{k-n}| / (t_k - t_{k-n}) beyond velocity_limit_rad_s, n = velocity_window_cycles (the
/// sample is added to the window first).
void velocity_rules(const SupervisorConfig& cfg, const Vec2& angles, double t_s, VelocityWindow* w,
                    RuleSink& sink) noexcept;

/// pressure-limit (a monitored pressure outside [min, max] for pressure_limit_cycles samples), force-limit (the
/// nominal muscle force at the measured contraction beyond force_measured_max_n for force_limit_cycles), supply-low
/// (supply below supply_min_pa for supply_low_cycles) and pressure-tracking (|p - p_model| beyond the residual limit
/// for pressure_residual_time_s), in that order.
void muscle_rules(const SupervisorConfig& cfg, const Measurements& m, const Vec3& p_model, double elapsed,
                  MuscleState* st, RuleSink& sink) noexcept;
/// The law at the contractions of the measured actuator positions (control::measured_contraction).
MeasuredMuscleLaw measured_muscle_law(const model::MuscleParams& m, const Vec3& actuator_m) noexcept;
/// model::muscle_force of muscle i at pressure p, written on the law's coefficients (bit for bit).
double law_force(const MeasuredMuscleLaw& law, int i, double pressure_pa) noexcept;
/// model::muscle_pressure of muscle i for a force, written on the law's coefficients (bit for bit).
double law_pressure(const MeasuredMuscleLaw& law, int i, double force_n) noexcept;
/// muscle_rules with the frame's law already computed (the supervisor's path).
void muscle_rules(const SupervisorConfig& cfg, const Measurements& m, const MeasuredMuscleLaw& law,
                  const Vec3& p_model, double elapsed, MuscleState* st, RuleSink& sink) noexcept;

/// torque-budget of the F/T sensor: |torque x or y| beyond interaction_torque_budget_nm for interaction_torque_time_s.
void interaction_torque_rules(const SupervisorConfig& cfg, const Vec3& torque_nm, double elapsed, double* time_over,
                              RuleSink& sink) noexcept;

// ---- the controller's use of the platform (kOk only) --------------------------------------------------------------

/// torque-budget of the observer (|tau_d_hat| beyond disturbance_budget_nm for disturbance_time_s) and
/// tracking-error (|q - q_ref| beyond tracking_error_limit_rad for tracking_error_time_s, on a fresh finite frame
/// and a finite reference; off when the limit is <= 0).
void controller_use_rules(const SupervisorConfig& cfg, const SupervisorInput& in, double dt, bool fresh,
                          const InputValidity& valid, ControllerUseState* st, RuleSink& sink) noexcept;

/// command-rate: the rate limit clipped (rate_clipped) for a net rate_clip_fault_time_s (leaky: +dt when clipping,
/// -dt when not); the signal is the voltage that asked for the largest step from the last one sent.
void command_rate_rules(const SupervisorConfig& cfg, bool rate_clipped, double dt, const Vec3& requested_v,
                        const Vec3& last_out_v, double* clip_time, RuleSink& sink) noexcept;

}  // namespace softankle::runtime::detail

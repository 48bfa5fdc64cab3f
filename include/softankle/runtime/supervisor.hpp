#pragma once
// The safety supervisor (docs/safety.md): sits between every controller and every valve, whoever wrote the
// controller, and runs after it each control period (libfranka's habit: the framework, not the user, enforces
// safety). It checks every input and output, limits what reaches the valves, and on a fault latches, ramps the
// muscle commands linearly to 0 V (at most 300 ms) and vents; only acknowledge() leaves the fault, and only once
// the cause is gone.
//
// Per period:  read -> controller step -> Supervisor::check(meas, ref, ctrl, ...) -> write the returned command.
// Real-time: check() is noexcept and allocates nothing; all state is fixed-size.
//
// Axes as in model::RangeOfMotion: q = [theta, phi], theta positive = inversion, phi positive = plantarflexion.
#include <cstdint>
#include <string>

#include "softankle/control/controller.hpp"
#include "softankle/core/measurements.hpp"
#include "softankle/core/types.hpp"
#include "softankle/model/params.hpp"
#include "softankle/model/subject.hpp"
#include "softankle/model/valve.hpp"
#include "softankle/runtime/supervisor_state.hpp"

namespace softankle::runtime {

/// One rule of the supervisor each. The numbering is stable (it is logged); kCount is not a fault.
enum class FaultCode : std::uint8_t {
  kNone = 0,
  kEstop,                 ///< the e-stop input is pressed
  kTiming,                ///< t or dt non-finite, or dt <= 0
  kNonFiniteMeasurement,  ///< a NaN/Inf in any measurement channel
  kNonFiniteReference,    ///< a NaN/Inf in the reference
  kNonFiniteCommand,      ///< a NaN/Inf in the controller's output
  kCommWatchdog,          ///< too many consecutive lost, stale, late or out-of-order frames
  kLoopOverrun,           ///< the loop stalled once, or overran grossly for several periods
  kSensorSpike,           ///< a channel jumped faster than the platform or a valve can move
  kSensorStuck,           ///< a channel bit-identical for many periods while its witness moved
  kFkDisagreement,        ///< goniometers vs forward kinematics of the transducers disagree (or FK fails)
  kSensorDrift,           ///< slow divergence of goniometers and forward kinematics (low-passed residual)
  kAngleLimit,            ///< an angle (goniometer or FK) beyond the range of motion shrunk by the margin
  kVelocityLimit,         ///< angular speed (from successive angles) beyond the limit
  kReferenceLimit,        ///< the reference leaves the angle limits or exceeds the reference speed limit
  kPressureLimit,         ///< a measured muscle pressure outside its plausible range
  kForceLimit,            ///< a muscle force (nominal model at the measured contraction) beyond the limit
  kSupplyLow,             ///< the supply pressure monitor reads below the minimum
  kPressureTracking,      ///< measured pressure vs a nominal valve model of the commands (leak, burst, stuck)
  kTorqueBudget,          ///< |F/T torque| or |tau_d_hat| beyond the interaction-torque budget for a time
  kTrackingError,         ///< |q - q_ref| beyond the limit for a time
  kCommandRate,           ///< the voltage rate limit clipped the controller persistently
  kRecordFailure,         ///< the run's record can no longer be kept (a log write failed, a disk is full)
  kCount
};
inline constexpr int kFaultCodeCount = static_cast<int>(FaultCode::kCount);

/// "none", "estop", "timing", "nonfinite-measurement", "nonfinite-reference", "nonfinite-command",
/// "comm-watchdog", "loop-overrun", "sensor-spike", "sensor-stuck", "fk-disagreement", "sensor-drift",
/// "angle-limit", "velocity-limit", "reference-limit", "pressure-limit", "force-limit", "supply-low",
/// "pressure-tracking", "torque-budget", "tracking-error", "command-rate", "record-failure"; "unknown" otherwise.
const char* to_string(FaultCode c) noexcept;
/// The inverse of to_string(); false (out untouched) for anything else.
bool parse_fault_code(const std::string& name, FaultCode* out);
/// Bit of a rule in SupervisorReport::active.
constexpr std::uint32_t fault_bit(FaultCode c) noexcept { return 1u << static_cast<unsigned>(c); }

/// Every limit of the supervisor, SI units. The constructor from a robot and a range of motion derives the
/// pressure, force and voltage limits, the period and the geometry from the robot (docs/safety.md gives every
/// default and why). The default constructor uses the default robot and range of motion.
struct SupervisorConfig {
  SupervisorConfig();
  SupervisorConfig(const model::RobotParams& robot, const model::RangeOfMotion& rom);

  model::RobotParams robot;     ///< nominal robot: geometry (FK), muscle model (force), valve maps, sensors
  model::RangeOfMotion rom;     ///< the subject's range of motion
  double period_s = 1e-3;       ///< nominal control period (= robot.integrator.control_period_s) [s]
  bool pressure_monitors = true;  ///< false: no muscle pressure monitors; the measured-pressure rules (range,
                                  ///< force, spike, stuck, tracking) are off, the commands are still clipped
  bool ft_sensor = true;          ///< false: no force/torque sensor; its stuck and budget rules are off

  // --- angles and speed
  double angle_margin_rad = deg2rad(3.0);        ///< limits = ROM shrunk by this on every side [rad]
  double velocity_limit_rad_s = 1.5;             ///< |dq/dt| of the goniometers, per axis [rad/s]
  int velocity_window_cycles = 10;               ///< speed = (q_k - q_{k-n}) / (t_k - t_{k-n}), n this [-]
  double reference_speed_limit_rad_s = 1.2;      ///< |qd_ref| per axis [rad/s]
  double tracking_error_limit_rad = deg2rad(15.0);  ///< |q - q_ref| per axis; <= 0 disables [rad]
  double tracking_error_time_s = 0.5;            ///< ... for this long [s]

  // --- pressures and forces
  double pressure_command_max_pa = 6e5;          ///< commands clipped to this (= muscle.max_pressure_pa) [Pa]
  double pressure_measured_max_pa = 6.3e5;       ///< a measured pressure above this is a fault [Pa]
  double pressure_measured_min_pa = -0.5e5;      ///< ... below this too (implausible) [Pa]
  int pressure_limit_cycles = 3;                 ///< consecutive periods before the pressure fault [-]
  double force_command_max_n = 1500.0;           ///< commands clipped so F(p_cmd, kappa) <= this (= rated) [N]
  double force_measured_max_n = 1650.0;          ///< F(p_meas, kappa_meas) above this is a fault [N]
  int force_limit_cycles = 5;                    ///< consecutive periods before the force fault [-]
  double supply_min_pa = 4.5e5;                  ///< supply monitor below this is a fault; 0: no monitor [Pa]
  int supply_low_cycles = 20;                    ///< consecutive periods before the supply fault [-]
  double pressure_residual_limit_pa = 0.6e5;     ///< |p_meas - p_model| per muscle [Pa]
  double pressure_residual_time_s = 0.05;        ///< ... for this long [s]

  // --- command rate
  double voltage_rate_limit_v_per_s = 100.0;     ///< |dV/dt| of each valve command (clipped) [V/s]
  double rate_clip_fault_time_s = 0.5;           ///< net clipped time (leaky: +dt clipped, -dt not) for a fault [s]

  // --- sensor plausibility: spikes (a jump above allowance + rate x elapsed between fresh samples)
  double spike_angle_rad = deg2rad(0.3);         ///< goniometer allowance (noise + quantisation) [rad]
  double spike_angle_rate_rad_s = 5.0;           ///< fastest physical platform speed [rad/s]
  double spike_actuator_m = 0.3e-3;              ///< transducer allowance [m]
  double spike_actuator_rate_m_s = 0.35;         ///< fastest physical wire speed [m/s]
  double spike_pressure_pa = 0.3e5;              ///< pressure monitor allowance [Pa]
  double spike_pressure_rate_pa_s = 1.5e7;       ///< fastest valve slew (6 bar / 40 ms) [Pa/s]
  // --- stuck (bit-identical for stuck_min_cycles while an independent witness moved by more than:)
  int stuck_min_cycles = 20;                     ///< fresh samples unchanged before a channel can be stuck [-]
  double stuck_angle_witness_rad = deg2rad(0.5); ///< goniometer: the FK angle of its axis moved [rad]
  double stuck_actuator_witness_m = 0.5e-3;      ///< transducer: its IK from the goniometers moved [m]
  double stuck_pressure_witness_pa = 0.15e5;     ///< pressure monitor: the valve model of the commands moved [Pa]
  double stuck_torque_witness_rad = deg2rad(2.0);///< F/T torque x/y: the angle of its axis moved [rad]
  bool check_ft_stuck = true;                    ///< false without a subject on real hardware (docs/safety.md)
  // --- goniometers vs forward kinematics of the displacement transducers
  double fk_disagreement_rad = deg2rad(2.0);     ///< |q_gonio - q_fk| per axis [rad]
  int fk_disagreement_cycles = 10;               ///< consecutive fresh samples (or FK failures) [-]
  double fk_residual_limit_m = 1e-3;             ///< FK fails when the length residual exceeds this [m]
  double drift_limit_rad = deg2rad(1.0);         ///< |low-passed (q_gonio - q_fk)| per axis [rad]
  double drift_time_constant_s = 0.5;            ///< of that low-pass [s]

  // --- communication and timing
  int comm_max_lost_cycles = 5;                  ///< more consecutive bad frames (or lost_cycles) is a fault [-]
  double max_sample_age_s = 3e-3;                ///< t_s - meas.t_s above this: the frame is late; <= 0 off [s]
  double overrun_factor = 5.0;                   ///< dt above this x period counts as a gross overrun [-]
  int overrun_cycles = 3;                        ///< consecutive gross overruns for a fault [-]
  double stall_s = 0.05;                         ///< one dt at least this long is a fault at once [s]

  // --- interaction-torque budget
  double interaction_torque_budget_nm = 15.0;    ///< |F/T torque x|, |torque y| [N m]
  double interaction_torque_time_s = 0.05;       ///< ... for this long [s]
  double disturbance_budget_nm = 15.0;           ///< |tau_d_hat| per axis [N m]
  double disturbance_time_s = 0.1;               ///< ... for this long [s]

  // --- what a fault does
  double ramp_down_s = 0.25;                     ///< linear ramp of the last safe voltages to 0, then vent; <= 0.3
  int ack_clean_cycles = 100;                    ///< every rule quiet this many periods before acknowledge() [-]
};

/// "" when the configuration is usable, else what is wrong (names the field). Every limit finite and of the
/// right sign, margins leaving a non-empty range, ramp_down_s in (0, 0.3], windows within the fixed buffers.
const char* validate(const SupervisorConfig& c) noexcept;

/// What check() reads each period. t_s is the loop's clock on the same time base as Measurements::t_s (the
/// age check compares them); dt_s the measured period; lost_cycles the I/O layer's count of consecutive frames
/// it did not receive (0 when it does not count).
struct SupervisorInput {
  const Measurements& meas;
  const control::Reference& ref;
  const control::ControlOutput& ctrl;
  double t_s;
  double dt_s;
  bool estop;          ///< true: the e-stop is pressed
  bool comm_ok;        ///< false: this period's frame was not received (meas is the last one)
  std::uint32_t lost_cycles;
  bool record_ok = true;  ///< false: the run's record is failing (the loop's sink is no longer healthy)
};

enum class SafetyState : std::uint8_t {
  kOk,        ///< the controller's output is passed (limited)
  kRampDown,  ///< a fault latched: the last safe voltages ramp linearly to 0
  kVented,    ///< every valve exhausts; acknowledge() to leave
};
const char* to_string(SafetyState s) noexcept;  ///< "ok", "ramp-down", "vented"

/// Bits of SupervisorReport::clipped.
enum ClipFlag : std::uint32_t {
  kClipNone = 0,
  kClipRate = 1u << 0,      ///< a voltage change was limited to the rate limit
  kClipPressure = 1u << 1,  ///< a voltage was limited to the pressure command limit (or to >= 0 V)
  kClipForce = 1u << 2,     ///< a voltage was limited by the muscle force limit at the measured contraction
};

/// What check() did, and the latched fault with the value that tripped it.
struct SupervisorReport {
  SafetyState state = SafetyState::kOk;
  FaultCode fault = FaultCode::kNone;  ///< the latched fault (kNone in kOk)
  const char* rule = "none";           ///< to_string(fault)
  const char* signal = "";             ///< what tripped: "theta", "phi_fk", "pressure2", "tau_d_hat_phi", ...
  double value = 0.0;                  ///< its value when it tripped (SI: rad, rad/s, Pa, N, N m, s, cycles)
  double limit = 0.0;                  ///< the limit it broke (same unit; signed for lower limits)
  double detect_t_s = 0.0;             ///< t_s of the period the fault latched [s]
  std::uint64_t detect_cycle = 0;      ///< check() count at that period (1 = the first check)
  // --- this period
  std::uint64_t cycle = 0;             ///< check() calls so far, this one included
  std::uint32_t active = 0;            ///< fault_bit() of every rule whose condition holds now (not latched ones)
  std::uint32_t clipped = kClipNone;   ///< ClipFlag bits of this period's output
  bool fresh = true;                   ///< this period's frame was new, in order and on time
  bool held = false;                   ///< the output was held (frame not fresh) in kOk
  double ramp_fraction = 1.0;          ///< fraction of the last safe voltages still commanded (0 when vented)
  std::uint32_t clean_cycles = 0;      ///< consecutive periods with every rule quiet
};

class Supervisor {
 public:
  /// Throws std::invalid_argument when validate(cfg) fails (construction time, not real-time).
  explicit Supervisor(const SupervisorConfig& cfg);

  /// Re-initialises every history (previous samples, filters, counters, the valve model) from a first
  /// measurement; the held output starts at the voltages of the measured pressures (0 V where they are not
  /// finite). A latched fault stays latched: only acknowledge() leaves it. check() before reset() resets at once.
  void reset(const Measurements& first) noexcept;

  /// One period: evaluates every rule, latches the first fault, returns what goes to the valves. In kOk: the
  /// controller's voltages, rate limited, clipped to the pressure and force limits (held instead when the frame is
  /// not fresh; a controller vent request is passed). In kRampDown: the last safe voltages x (1 - elapsed/ramp).
  /// In kVented: vent. `report` may be null.
  ValveCommand check(const SupervisorInput& in, SupervisorReport* report) noexcept;

  SafetyState state() const noexcept { return state_; }
  FaultCode fault() const noexcept { return fault_; }
  /// Leaves a latched fault: true (and kOk, every filter re-initialised, output from 0 V) only when vented and
  /// every rule has been quiet for ack_clean_cycles periods; false otherwise. true in kOk (nothing to leave).
  bool acknowledge() noexcept;
  /// to_string() of the latched fault ("none" in kOk).
  const char* fault_name() const noexcept { return to_string(fault_); }
  /// The latched fault with what tripped it, e.g. "angle-limit theta=-0.2275 limit=-0.2094" (SI units); "" in kOk.
  /// Lives as long as the supervisor; changes only when a fault latches or is acknowledged.
  const char* fault_text() const noexcept { return text_; }
  /// The platform's pose from the displacement transducers (the rules' forward kinematics, warm-started from the
  /// last cycle's), and whether it converged in the last cycle that had a fresh, finite sample [rad].
  const Vec2& transducer_pose() const noexcept { return fk_q_; }
  bool transducer_pose_ok() const noexcept { return fk_ok_; }
  const SupervisorConfig& config() const noexcept { return cfg_; }
  /// The last report check() produced.
  const SupervisorReport& last_report() const noexcept { return report_; }
  /// Headroom: the largest value / limit each rule has seen since construction or clear_peaks() (1 = at the
  /// limit; for the angle rules |q - mid| / half-range; for the command rate the requested step / allowed step).
  double peak_ratio(FaultCode c) const noexcept;
  void clear_peaks() noexcept;

 private:
  detail::RuleSink sink(detail::Trip* first) noexcept;
  void evaluate(const SupervisorInput& in, double dt, bool fresh, detail::RuleSink& sink) noexcept;
  void evaluate_measurement(const Measurements& m, detail::RuleSink& sink) noexcept;
  Vec3 output_from_controller(const SupervisorInput& in, double dt, std::uint32_t* clipped,
                              detail::RuleSink& sink) noexcept;
  void update_valve_model(const Vec3& voltage, bool vent, double dt) noexcept;

  SupervisorConfig cfg_;
  Vec3 home_lengths_ = Vec3::Zero();  // wire lengths at the home pose [m]
  detail::AngleLimits limits_;        // angle limits [rad]
  double v_cmd_max_ = 0.0;            // voltage of pressure_command_max_pa [V]

  bool initialised_ = false;
  SafetyState state_ = SafetyState::kOk;
  FaultCode fault_ = FaultCode::kNone;
  SupervisorReport report_;
  detail::Trip latched_;
  std::uint64_t cycle_ = 0;
  double peak_ratio_[kFaultCodeCount] = {};

  // last fresh frame
  Measurements last_;
  bool have_last_ = false;
  // the rule families' state (supervisor_rules.hpp)
  detail::VelocityWindow window_;
  Vec2 fk_q_ = Vec2::Zero();  // forward kinematics, warm start and last solution
  bool fk_ok_ = false;
  detail::FkAgreement fk_agreement_;
  detail::StuckState stuck_;
  detail::MuscleState muscle_;
  int overrun_count_ = 0, stale_count_ = 0;
  double ft_time_ = 0.0, rate_clip_time_ = 0.0;
  detail::ControllerUseState use_;
  std::uint32_t clean_cycles_ = 0;
  // nominal valve model of the commands that went out (pressure tracking, pressure witness)
  model::DelayLine delay_[3];
  Vec3 p_model_ = Vec3::Zero();
  detail::MeasuredMuscleLaw law_;  // the nominal muscle law at this frame's measured contractions
  // output
  Vec3 last_out_ = Vec3::Zero();   // last voltages sent [V]
  bool last_vent_ = false;         // the last command vented
  Vec3 ramp_from_ = Vec3::Zero();  // last safe voltages at the fault [V]
  double ramp_elapsed_s_ = 0.0;
  double fault_t_s_ = 0.0;
  char text_[64] = {};
};

}  // namespace softankle::runtime

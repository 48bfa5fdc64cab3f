#pragma once
// A scenario: what one run of the simulated robot is (docs/scenarios.md). Loaded from YAML, validated with every
// problem named (file, key, value, accepted range). Open loop (per-muscle voltage or pressure profiles) or closed
// loop (a desired trajectory and a controller), with or without a subject, with external resistances and faults.
#include <array>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "softankle/control/trajectory.hpp"
#include "softankle/core/types.hpp"
#include "softankle/model/params.hpp"
#include "softankle/model/subject.hpp"
#include "softankle/sim/plant.hpp"
#include "softankle/sim/sensors.hpp"

namespace softankle::sim {

/// A scalar signal of time: constant, steps, ramp, sine, a linear chirp, or samples (linear interpolation: from a CSV
/// file, or a triangle sweep's vertices). A pseudo-random binary sequence is steps.
struct Profile {
  enum class Kind { kConstant, kSteps, kRamp, kSine, kSamples, kChirp } kind = Kind::kConstant;
  double value = 0.0;                 ///< constant; initial value of steps
  std::vector<double> times_s;        ///< steps: switching times; samples: sample times
  std::vector<double> values;         ///< steps: value from each time on; samples: values
  double start_s = 0.0, end_s = 1.0;  ///< ramp
  double from = 0.0, to = 0.0;        ///< ramp
  double offset = 0.0, amplitude = 0.0, frequency_hz = 0.0, phase_rad = 0.0;  ///< sine; chirp (from frequency_hz)
  double to_frequency_hz = 0.0;       ///< chirp: the frequency at end_s (linear in time from start_s) [Hz]
  double at(double t) const noexcept;
};

/// Open-loop drive: one profile per muscle, in volts or in bar (converted to volts by the valve map).
struct OpenLoop {
  bool pressure_mode = false;         ///< false: profiles are voltages [V]; true: pressures [bar]
  std::array<Profile, 3> muscles;
};

/// A window during which an external force acts on the platform (e.g. a hand holding the toe back).
struct ResistanceWindow {
  double start_s = 0.0;
  double duration_s = 0.0;
  Vec3 point_m{0.12, 0.0, 0.0};       ///< moving frame [m]
  Vec3 force_n = Vec3::Zero();        ///< fixed frame [N]
};

/// External forces given per cycle of a periodic trajectory (the paper's sudden-resistance test): in cycle k after the
/// approach, from `onset_phase_deg` into it, a force of phases[k].force_n for phases[k].duration_s along Z at
/// `point_m`, its sign against the desired motion of that point over the window (at most half a cycle of it).
/// Expanded into resistance windows when the run is set up (expand_cycle_resistance()).
struct CycleResistance {
  struct Phase {
    double force_n = 0.0;      ///< >= 0; 0: no force in this cycle [N]
    double duration_s = 0.0;   ///< shorter than a cycle [s]
  };
  std::vector<Phase> phases;    ///< one per cycle, from the first cycle after the approach
  double onset_phase_deg = 0.0; ///< where in its cycle each force starts [deg]
  Vec3 point_m{0.12, 0.0, 0.0}; ///< moving frame: the toe [m]
};

/// A plant-level fault switched on at a time (burst muscle, leak, supply loss, stuck valve).
struct ActuatorFaultEvent {
  enum class Kind { kSupplyLoss, kLeak, kBurst, kValveStuck } kind = Kind::kSupplyLoss;
  double start_s = 0.0;
  int muscle = 0;                     ///< 0..2 (leak, burst, stuck)
  double value = 0.0;                 ///< supply: remaining fraction; leak: rate [1/s]
};

/// A scenario's changes to its subject's voluntary effort (`subject_effort:`, docs/scenarios.md): each key given
/// replaces the subject's value from config/subjects.yaml; the others are kept. SI units, as model::VoluntaryEffort.
struct EffortOverride {
  std::optional<double> strength_fraction;     ///< [-]
  std::optional<Vec2> healthy_peak_nm;         ///< [N m]
  std::optional<double> reaction_delay_s;      ///< [s]
  std::optional<Vec2> stiffness_nm_per_rad;    ///< [N m/rad]
  std::optional<Vec2> damping_nms_per_rad;     ///< [N m s/rad]
  std::optional<double> motor_noise_fraction;  ///< [-]
  std::optional<double> noise_bandwidth_hz;    ///< [Hz]
  /// True when any key is given.
  bool any() const noexcept;
  /// Replaces the fields given.
  void apply(model::VoluntaryEffort* effort) const noexcept;
};

/// A scenario's changes to its subject's spasticity (`subject_spasticity:`), as EffortOverride.
struct SpasticityOverride {
  std::optional<Vec2> threshold_speed_rad_s;  ///< [rad/s]
  std::optional<Vec2> gain_nms_per_rad;       ///< [N m s/rad]
  bool any() const noexcept;
  void apply(model::Spasticity* spasticity) const noexcept;
};

struct Scenario {
  std::string name;
  std::string file;                   ///< where it was loaded from ("" if built in code)
  std::string description;
  double duration_s = 10.0;
  std::uint64_t seed = 1;
  std::string robot_file;             ///< "" = the shipped config/robot.yaml
  std::string truth_file;             ///< "" = the shipped config/truth.yaml; "none" = true robot = nominal
  std::optional<int> subject_id;      ///< 1..5 from config/subjects.yaml
  model::TorqueProfile subject_torque;
  EffortOverride subject_effort;          ///< applied to the subject when the run is set up
  SpasticityOverride subject_spasticity;  ///< likewise
  Vec2 initial_pose_rad = Vec2::Zero();
  double pretension_n = 60.0;
  bool sensor_noise = true;
  std::optional<OpenLoop> open_loop;
  std::optional<control::TrajectorySpec> trajectory;
  std::string controller;             ///< default controller of a closed-loop scenario ("" = must be given)
  double evaluate_from_s = 0.0;       ///< metrics window start (after the approach) [s]
  std::vector<ResistanceWindow> resistance;
  std::optional<CycleResistance> cycle_resistance;  ///< expanded into `resistance` when the run is set up
  std::vector<SensorFault> sensor_faults;
  std::vector<ActuatorFaultEvent> actuator_faults;
};

/// Everything a run was built from (resolved files, the drawn subject, the true and nominal robots).
struct RunSetup {
  Scenario scenario;
  model::RobotParams nominal;        ///< what the controller is given
  model::RobotParams truth;          ///< what the plant runs
  model::TruthOffsets offsets;
  bool truth_is_nominal = false;
  std::optional<model::Subject> subject;  ///< with the impedance drawn for this seed
  std::string robot_file, truth_file, subjects_file;
};

/// The cycle onsets of a cycle resistance on `trajectory` (the approach, then one cycle per phase) [s].
std::vector<double> cycle_onsets_s(const CycleResistance& r, const control::Trajectory& trajectory);
/// The resistance windows of a cycle resistance on `trajectory` (one per phase with a force). Throws
/// softankle::Error when the trajectory is not periodic or a phase is longer than a cycle.
std::vector<ResistanceWindow> expand_cycle_resistance(const CycleResistance& r, const control::Trajectory& trajectory);

/// The external force of the scenario at time t of a run: the sum of the resistance windows open at t (the point of
/// the last one), or `none` (its point kept, no force) when no window is open.
ExternalForce external_force_at(const Scenario& sc, double t, const ExternalForce& none) noexcept;

/// The scenario's timed plant events at time t of a run with control period `period` (the simulated robot applies
/// them before each plant step): an actuator fault switches on in the period that contains its start (its muscle
/// index held to 0..2); the external force is that of external_force_at().
void apply_scenario_events(const Scenario& sc, double t, double period, PlantState* ps) noexcept;

}  // namespace softankle::sim

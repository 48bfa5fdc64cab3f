#pragma once
// Runs a scenario on the simulated robot, open loop or with a controller, and keeps one log row per control period
// (docs/scenarios.md). The log is preallocated for the whole run; the loop itself allocates nothing.
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "softankle/control/controller.hpp"
#include "softankle/core/huge_pages.hpp"
#include "softankle/model/params.hpp"
#include "softankle/model/subject.hpp"
#include "softankle/sim/plant.hpp"
#include "softankle/sim/scenario.hpp"

namespace softankle::sim {

/// One control period of a run. Angles [rad], positions [m], torques [N m], pressures [Pa], voltages [V].
struct LogRow {
  double t_s = 0.0;
  Vec2 q_desired = Vec2::Zero();
  Vec2 q_measured = Vec2::Zero();
  Vec2 q_true = Vec2::Zero();
  Vec3 x_desired = Vec3::Zero();       ///< desired actuator positions (IK of q_desired)
  Vec3 x_measured = Vec3::Zero();
  control::ControlOutput control;      ///< controller diagnostics (zero in open loop, but the command)
  Vec3 pressure_pa = Vec3::Zero();     ///< true muscle pressures
  Vec3 muscle_force_n = Vec3::Zero();  ///< true muscle forces
  Vec2 human_torque = Vec2::Zero();    ///< subject's torque on the platform (truth)
  Vec2 external_torque = Vec2::Zero(); ///< generalised torque of the external resistance (truth)
  double external_force_n = 0.0;       ///< magnitude of the external resistance
};

/// A run's log, one row per control period, in memory that fills with few page faults (core/huge_pages.hpp).
using LogRows = std::vector<LogRow, HugePageAllocator<LogRow>>;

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

/// Resolves the scenario's files and builds the robots and the subject; throws config::ConfigError.
RunSetup prepare_run(const Scenario& scenario);

struct RunResult {
  LogRows rows;
  std::string controller;            ///< "" for open loop
  double evaluate_from_s = 0.0;
  double evaluate_to_s = 0.0;
  std::uint32_t plant_nonfinite = 0;
  bool aborted = false;              ///< the state left the physical range (e.g. open-loop runaway)
  std::string abort_reason;
};

/// The scenario's timed plant events at time t of a run with control period `period` (sim::run and the runtime's
/// simulated backend apply them before each plant step): an actuator fault switches on in the period that contains
/// its start (its muscle index held to 0..2); the external force is the sum of the resistance windows open at t.
void apply_scenario_events(const Scenario& sc, double t, double period, PlantState* ps) noexcept;

/// Desired trajectory sample at time t (closed loop).
using ReferenceFn = std::function<control::Reference(double t)>;

/// Runs the scenario. `controller` null: open loop from scenario.open_loop. Otherwise `reference` gives q_d(t).
/// `progress` (optional) is called about every simulated second with the fraction done.
RunResult run(const RunSetup& setup, control::Controller* controller, const ReferenceFn& reference,
              const std::function<void(double)>& progress = {});

/// Writes the log as CSV with a header that gives every column's unit (angles in deg, positions in mm,
/// pressures in bar). Returns false when the file cannot be written.
bool write_log_csv(const RunResult& result, const std::string& path);

}  // namespace softankle::sim

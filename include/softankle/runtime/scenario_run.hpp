#pragma once
// From a loaded scenario to the parts of the one closed loop (docs/architecture.md): the controller, the trajectory,
// the supervisor's limits and the loop's timing. `simulate`, `reproduce`, `run` and a study's task all build their
// run here, so that they differ only in the clock, the backend and the record sink.
#include <functional>
#include <memory>
#include <optional>
#include <string>

#include "softankle/control/controller.hpp"
#include "softankle/control/trajectory.hpp"
#include "softankle/runtime/loop.hpp"
#include "softankle/runtime/supervisor.hpp"
#include "softankle/sim/scenario.hpp"

namespace softankle::runtime {

/// Builds the controller `name` for a run: its configuration from config/controllers/<name>.yaml (or
/// `controller_file` when given) and the run's nominal robot (the true one for an "oracle" controller).
using ControllerMaker = std::function<std::unique_ptr<control::Controller>(
    const std::string& name, const std::string& controller_file, const sim::RunSetup& setup)>;

/// The parts of one run besides its clock, backend and sink.
struct RunPlan {
  std::string controller_name;                    ///< "open-loop" for an open-loop scenario
  std::unique_ptr<control::Controller> controller;
  std::optional<control::Trajectory> trajectory;  ///< closed loop only
  SupervisorConfig supervisor;                    ///< the nominal robot and the range of motion
  LoopConfig loop;                                ///< period, duration, geometry
  /// The loop's parts, wired: the trajectory (null in open loop) and a loop built from this plan.
  const control::Trajectory* trajectory_ptr() const noexcept { return trajectory ? &*trajectory : nullptr; }
};

/// The range of motion a run is held to: the subject's, or the default one without a subject.
model::RangeOfMotion run_range_of_motion(const sim::RunSetup& setup);

/// The plan of a run. Closed loop: the controller `controller_name` ("" = the scenario's own; one is required) made
/// by `maker`, the scenario's trajectory checked against the range of motion. Open loop: the scenario's profiles
/// played as a controller (a controller name is refused), and no tracking-error rule. The supervisor is the
/// default one for the nominal robot and the range of motion; the loop runs at the robot's control period for the
/// scenario's duration. Throws softankle::Error for bad input.
RunPlan plan_run(const sim::RunSetup& setup, const std::string& controller_name, const std::string& controller_file,
                 const ControllerMaker& maker);

/// Records a run of `plan` can make at most: its cycles, the stop ramp, the time after a fault, and a margin.
std::size_t record_capacity(const RunPlan& plan);

/// Plays an open-loop scenario's profiles (voltages, or pressures through the valve map) as a controller, on the
/// sample's time from the first sample on.
class OpenLoopPlayer final : public control::Controller {
 public:
  OpenLoopPlayer(const sim::OpenLoop& profiles, const model::ValveParams& valve);
  const char* name() const noexcept override { return "open-loop"; }
  void reset(const Measurements& first) noexcept override;
  Status step(const Measurements& meas, const control::Reference& ref, double dt,
              control::ControlOutput* out) noexcept override;

 private:
  sim::OpenLoop profiles_;
  model::ValveParams valve_;
  double t0_s_ = 0.0;
};

/// Calls `progress(fraction)` about every simulated second of a run of `duration_s` (a LoopScript).
class ProgressScript final : public LoopScript {
 public:
  ProgressScript(double duration_s, std::function<void(double)> progress)
      : duration_s_(duration_s), progress_(std::move(progress)) {}
  void on_cycle(double t_s, Loop& loop) noexcept override;

 private:
  double duration_s_;
  std::function<void(double)> progress_;
  double next_s_ = 0.0;
};

}  // namespace softankle::runtime

#include "softankle/runtime/scenario_run.hpp"

#include <cmath>
#include <stdexcept>

#include "softankle/core/error.hpp"
#include "softankle/model/valve.hpp"

namespace softankle::runtime {

model::RangeOfMotion run_range_of_motion(const sim::RunSetup& setup) {
  return setup.subject ? setup.subject->rom : model::RangeOfMotion{};
}

RunPlan plan_run(const sim::RunSetup& setup, const std::string& controller_name, const std::string& controller_file,
                 const ControllerMaker& maker) {
  const sim::Scenario& sc = setup.scenario;
  const model::RangeOfMotion rom = run_range_of_motion(setup);
  RunPlan plan;
  if (sc.trajectory) {
    plan.controller_name = !controller_name.empty() ? controller_name : sc.controller;
    if (plan.controller_name.empty()) {
      throw Error(Problem{sc.file, "controller", "",
                          "a controller for this closed-loop scenario: give --controller NAME or a 'controller:' key"});
    }
    plan.trajectory = control::make_trajectory(*sc.trajectory, sc.initial_pose_rad, sc.duration_s, rom);
    plan.controller = maker(plan.controller_name, controller_file, setup);
    if (!plan.controller) throw Error("controller '" + plan.controller_name + "' could not be built");
  } else if (sc.open_loop) {
    if (!controller_name.empty()) {
      throw Error(Problem{sc.file, "trajectory", "",
                          "a 'trajectory' section: --controller needs a closed-loop scenario (this one is open loop)"});
    }
    plan.controller = std::make_unique<OpenLoopPlayer>(*sc.open_loop, setup.truth.valve);
    plan.controller_name = "open-loop";
  } else {
    throw Error(Problem{sc.file, "trajectory", "", "a 'trajectory' or an 'open_loop' section"});
  }
  plan.supervisor = SupervisorConfig(setup.nominal, rom);
  if (!plan.trajectory) plan.supervisor.tracking_error_limit_rad = 0.0;  // open loop: no reference to track
  plan.loop.period_s = setup.truth.integrator.control_period_s;
  plan.loop.duration_s = sc.duration_s;
  plan.loop.geometry = setup.nominal.geometry;
  return plan;
}

std::size_t record_capacity(const RunPlan& plan) {
  const LoopConfig& c = plan.loop;
  const double tail = c.stop_ramp_s + std::max(0.0, c.after_fault_s);
  const double cycles = std::ceil((c.duration_s + tail) / c.period_s);
  if (!(cycles < 1e9)) throw Error(Problem{"", "duration_s", std::to_string(c.duration_s), "a finite run"});
  return static_cast<std::size_t>(cycles) + 16;
}

// ---- open-loop profiles as a controller -------------------------------------------------------------------------

OpenLoopPlayer::OpenLoopPlayer(const sim::OpenLoop& profiles, const model::ValveParams& valve)
    : profiles_(profiles), valve_(valve) {}

void OpenLoopPlayer::reset(const Measurements& first) noexcept { t0_s_ = first.t_s; }

Status OpenLoopPlayer::step(const Measurements& meas, const control::Reference& ref, double dt,
                            control::ControlOutput* out) noexcept {
  (void)ref;
  (void)dt;
  const double t = meas.t_s - t0_s_;
  *out = control::ControlOutput{};
  for (int i = 0; i < 3; ++i) {
    const double v = profiles_.muscles[static_cast<std::size_t>(i)].at(t);
    out->command.voltage_v[i] = profiles_.pressure_mode ? model::valve_voltage_from_pressure(valve_, bar2pa(v)) : v;
    out->pressure_cmd_pa[i] = model::valve_pressure_from_voltage(valve_, out->command.voltage_v[i]);
  }
  out->q_hat = meas.angles_rad;
  return out->command.voltage_v.allFinite() ? Status::kOk : Status::kNonFinite;
}

// ---- progress ---------------------------------------------------------------------------------------------------

void ProgressScript::on_cycle(double t_s, Loop& loop) noexcept {
  (void)loop;
  if (!progress_ || t_s < next_s_) return;
  next_s_ = t_s + 1.0;
  try {
    progress_(duration_s_ > 0.0 ? std::min(1.0, t_s / duration_s_) : 1.0);
  } catch (...) {  // a progress line that fails to print must not end the run
  }
}

}  // namespace softankle::runtime

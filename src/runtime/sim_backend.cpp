#include "softankle/runtime/sim_backend.hpp"

#include <algorithm>
#include <cmath>

#include "clock.hpp"

namespace softankle::runtime {

SimBackend::SimBackend(const sim::RunSetup& setup, const SimBackendOptions& options)
    : scenario_(setup.scenario), options_(options) {
  sim::PlantConfig pc;
  pc.robot = setup.truth;
  pc.subject = setup.subject;
  pc.seed = scenario_.seed;
  pc.sensor_noise = scenario_.sensor_noise;
  plant_ = std::make_unique<sim::Plant>(pc);
  period_s_ = setup.truth.integrator.control_period_s;
  held_ = vent_command();
  options_.max_catch_up_steps = std::max(1, options_.max_catch_up_steps);
}

SimBackend::~SimBackend() = default;

bool SimBackend::on_configure(std::string* error) {
  (void)error;
  if (!configured_once_) {
    // The robot as it stands before the run: at rest at the scenario's pose, the muscles at the pretension.
    plant_->reset(scenario_.initial_pose_rad, scenario_.pretension_n);
    for (const auto& f : scenario_.sensor_faults) plant_->mutable_state().sensors.add_fault(f);
    configured_once_ = true;
  }
  first_read_ = true;
  return true;
}

bool SimBackend::on_acknowledge(std::string* error) {
  if (drop_ > 0) {
    *error = "the simulated robot is still not delivering samples";
    return false;
  }
  return true;
}

void SimBackend::step_plant() noexcept {
  sim::PlantState& ps = plant_->mutable_state();
  sim::apply_scenario_events(scenario_, ps.t_s, period_s_, &ps);
  plant_->step(held_);
  ++steps_;
}

int SimBackend::steps_due() noexcept {
  if (!options_.follow_wall_clock) return 1;
  const auto period_ns = static_cast<std::int64_t>(std::llround(period_s_ * 1e9));
  const std::int64_t elapsed_ns = detail::monotonic_ns() - wall_origin_ns_;
  const auto due = static_cast<std::uint64_t>(std::max<std::int64_t>(0, elapsed_ns / period_ns));
  const std::uint64_t n = std::min<std::uint64_t>(due > wall_steps_ ? due - wall_steps_ : 0,
                                                  static_cast<std::uint64_t>(options_.max_catch_up_steps));
  wall_steps_ += n;  // what the cap leaves is caught up at the next reads
  return static_cast<int>(n);
}

bool SimBackend::on_read(Measurements* out) noexcept {
  if (first_read_) {
    first_read_ = false;
    const auto period_ns = static_cast<std::int64_t>(std::llround(period_s_ * 1e9));
    wall_origin_ns_ = detail::monotonic_ns() - period_ns / 2;
    wall_steps_ = 0;
  } else {
    const int n = steps_due();
    for (int k = 0; k < n; ++k) step_plant();
    if (n == 0) {
      ++early_reads_;
      return false;  // read again within the same plant period: no new sample yet
    }
  }
  if (drop_ > 0) {
    --drop_;
    return false;
  }
  plant_->measure(out);
  return true;
}

bool SimBackend::on_write(const ValveCommand& cmd) noexcept {
  held_ = cmd;
  return true;
}

}  // namespace softankle::runtime

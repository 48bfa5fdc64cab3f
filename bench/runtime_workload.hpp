#pragma once
// The workload both runtime benchmarks (runtime_bench, udp_bench) drive: subject 1 on the paper's sine after a 2-s
// approach, controlled by abs-smc-bounded (the paper's adaptive law winds up within a 60-s run and the supervisor
// then stops it: docs/controllers.md, "Long sessions").
#include <cstdlib>
#include <exception>
#include <memory>
#include <string>

#include "softankle/config/loader.hpp"
#include "softankle/control/trajectory.hpp"
#include "softankle/experiment/simulate.hpp"
#include "softankle/runtime/scenario_run.hpp"
#include "softankle/sim/scenario.hpp"

namespace softankle::bench {

/// Seconds of a real-time run: SOFTANKLE_BENCH_SECONDS (a smoke run), else 60.
inline double bench_seconds() {
  const char* env = std::getenv("SOFTANKLE_BENCH_SECONDS");
  const double s = env != nullptr ? std::atof(env) : 60.0;
  return s > 0.0 ? s : 60.0;
}

/// Subject 1 with the default true robot, seed 1, long enough for any run.
inline sim::RunSetup bench_setup(const char* name) {
  sim::Scenario sc;
  sc.name = name;
  sc.duration_s = 1e6;
  sc.seed = 1;
  sc.subject_id = 1;
  return config::prepare_run(sc);
}

/// The paper's sine (10 deg, 0.1 Hz) after a 2-s approach from home.
inline control::Trajectory bench_trajectory() {
  control::PaperSineParams p;
  p.amplitude_rad = deg2rad(10.0);
  p.frequency_hz = 0.1;
  p.duration_s = 1e6;
  return control::Trajectory::paper_sine(p).with_approach(Vec2::Zero(), 2.0);
}

/// abs-smc-bounded from the shipped configuration; if it cannot be built, a fixed-pressure player (said in the
/// label).
inline std::unique_ptr<control::Controller> bench_controller(const sim::RunSetup& setup, std::string* label) {
  try {
    auto c = config::default_controller_maker()("abs-smc-bounded", "", setup);
    if (c) {
      *label = "abs-smc-bounded";
      return c;
    }
  } catch (const std::exception&) {
  }
  sim::OpenLoop ol;
  ol.pressure_mode = true;
  for (auto& m : ol.muscles) m.value = 1.3;
  *label = "fixed-pressure";
  return std::make_unique<runtime::OpenLoopPlayer>(ol, setup.nominal.valve);
}

}  // namespace softankle::bench

// The C++ side of what bench/python_bench.py measures from Python (docs/performance.md, "Python"): the same calls
// with the same inputs, so that the difference is the binding's cost.
//   build/release/bench/python_reference_bench --benchmark_repetitions=5
//   PYTHONPATH=build/release/python /usr/bin/python3 bench/python_bench.py
#include <benchmark/benchmark.h>

#include <cmath>
#include <memory>
#include <string>
#include <vector>

#include "softankle/config/loader.hpp"
#include "softankle/control/factory.hpp"
#include "softankle/experiment/simulate.hpp"
#include "softankle/model/kinematics.hpp"

using namespace softankle;

namespace {

// The poses of python_bench.py: a 10-deg circle sampled at N points.
std::vector<double> circle(std::size_t n) {
  std::vector<double> q(2 * n);
  for (std::size_t i = 0; i < n; ++i) {
    const double a = 2.0 * kPi * static_cast<double>(i) / static_cast<double>(n);
    q[2 * i] = deg2rad(10.0) * std::sin(a);
    q[2 * i + 1] = deg2rad(10.0) * std::cos(a);
  }
  return q;
}

// softankle.ik's loop over 1e5 poses, model::inverse_kinematics_rows (lengths, actuator positions, contractions,
// Jacobian, feasibility), called from C++.
// Into output buffers reused from one iteration to the next (warm in memory), or, as softankle.ik does with the
// numpy arrays it returns, into buffers allocated for each call (uninitialised, like numpy.empty: the first write
// of each page faults it in).
void ik_poses(benchmark::State& st, bool fresh_output) {
  const model::RobotParams robot = config::load_robot(config::config_path("robot.yaml"));
  constexpr std::size_t kN = 100000;
  const std::vector<double> q = circle(kN);
  std::unique_ptr<double[]> l(new double[3 * kN]), a(new double[3 * kN]), c(new double[3 * kN]),
      j(new double[6 * kN]);
  std::unique_ptr<bool[]> f(new bool[kN]);
  for (auto _ : st) {
    if (fresh_output) {
      l.reset(new double[3 * kN]);
      a.reset(new double[3 * kN]);
      c.reset(new double[3 * kN]);
      j.reset(new double[6 * kN]);
      f.reset(new bool[kN]);
    }
    model::inverse_kinematics_rows(robot.geometry, robot.muscle, q.data(), kN, l.get(), a.get(), c.get(), j.get(),
                                   f.get());
    benchmark::DoNotOptimize(l.get());
    benchmark::DoNotOptimize(j.get());
    benchmark::DoNotOptimize(f.get());
  }
}
void BM_IkPoses100k(benchmark::State& st) { ik_poses(st, false); }
BENCHMARK(BM_IkPoses100k)->Unit(benchmark::kMillisecond);
void BM_IkPoses100kFreshOutput(benchmark::State& st) { ik_poses(st, true); }
BENCHMARK(BM_IkPoses100kFreshOutput)->Unit(benchmark::kMillisecond);

// One ABS-SMC step with the shipped configuration and the nominal robot (softankle.make_controller("abs-smc")),
// on the inputs python_bench.py feeds (the paper's sine, 1024 samples in a ring).
void BM_AbsSmcStepShipped(benchmark::State& st) {
  sim::Scenario bare;
  const sim::RunSetup setup = config::prepare_run(bare);
  auto c = control::make_controller("abs-smc", config::load_named_controller_config("abs-smc"), setup.nominal);
  constexpr int kN = 1024;
  std::vector<Measurements> ms(kN);
  std::vector<control::Reference> rs(kN);
  for (int i = 0; i < kN; ++i) {
    const double t = 1e-3 * (i + 1), w = 2.0 * kPi * 0.1, amp = deg2rad(10.0);
    rs[i].q = Vec2(amp * std::sin(w * t), amp * std::cos(w * t));
    rs[i].qd = Vec2(amp * w * std::cos(w * t), -amp * w * std::sin(w * t));
    rs[i].qdd = -w * w * rs[i].q;
    ms[i].t_s = t;
    ms[i].sequence = static_cast<std::uint64_t>(i + 1);
    ms[i].angles_rad = rs[i].q + Vec2(1e-3 * std::sin(7.0 * t), -1e-3 * std::cos(5.0 * t));
    ms[i].actuator_m = model::actuator_state(setup.nominal.geometry, setup.nominal.muscle, ms[i].angles_rad).actuator_m;
  }
  c->reset(ms[0]);
  control::ControlOutput out;
  int i = 0;
  for (auto _ : st) {
    c->step(ms[i], rs[i], 1e-3, &out);
    benchmark::DoNotOptimize(out);
    i = (i + 1) & (kN - 1);
  }
}
BENCHMARK(BM_AbsSmcStepShipped);

// softankle simulate scenarios/sine-subject-1.yaml --controller abs-smc, every record kept, no files: what
// softankle.simulate("sine-subject-1", "abs-smc") runs before it turns the records into numpy columns.
void BM_SimulateSineSubject1(benchmark::State& st) {
  experiment::SimulateRequest req;
  req.scenario_path = std::string(SOFTANKLE_SOURCE_DIR) + "/scenarios/sine-subject-1.yaml";
  req.controller = "abs-smc";
  const auto maker = config::default_controller_maker();
  for (auto _ : st) {
    const auto out = experiment::simulate(req, maker);
    benchmark::DoNotOptimize(out.rows.data());
  }
}
BENCHMARK(BM_SimulateSineSubject1)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace

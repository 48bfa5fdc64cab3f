// Timing of the fixed-rate loop (docs/performance.md, "Runtime timing"; docs/runtime.md).
//
//   build/release/bench/runtime_bench                                  # 60 s at 1 kHz per backend
//   SOFTANKLE_BENCH_SECONDS=2 build/release/bench/runtime_bench        # a short smoke run (CI)
//   build/release/bench/runtime_bench --benchmark_filter=Compute       # the cost of one cycle only
//
// BM_LoopTiming_*: one real-time run of the whole cycle (read -> ABS-SMC -> supervisor -> write -> log ring, the
// writer thread draining to a CSV file) on a backend, sleeping to absolute deadlines; the counters are the period
// jitter |dt - T| and the wake-up latency (p50, p99, p99.9, max, in microseconds), the overruns and missed deadlines,
// the longest cycle (read..record) and whether memory locking and SCHED_FIFO were granted. Adding a backend is one
// more BENCHMARK_CAPTURE with its maker.
// BM_CycleCompute_Sim: the same cycle in fast mode (no sleeping), timed per cycle.
#include <benchmark/benchmark.h>

#include <cstdlib>
#include <filesystem>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "softankle/control/trajectory.hpp"
#include "softankle/experiment/simulate.hpp"
#include "softankle/runtime/log_ring.hpp"
#include "softankle/runtime/loop.hpp"
#include "softankle/runtime/sim_backend.hpp"
#include "softankle/runtime/supervisor.hpp"

#include "runtime_workload.hpp"

using namespace softankle;

namespace {

using bench::bench_controller;
using bench::bench_seconds;
using bench::bench_trajectory;
sim::RunSetup bench_setup() { return bench::bench_setup("runtime-bench"); }

using BackendFactory =
    std::function<std::unique_ptr<runtime::HardwareInterface>(const sim::RunSetup&, runtime::Clock&)>;

std::unique_ptr<runtime::HardwareInterface> sim_backend(const sim::RunSetup& setup, runtime::Clock& clock) {
  return std::make_unique<runtime::SimBackend>(setup, clock);
}

void us_counter(benchmark::State& st, const char* name, double seconds) {
  st.counters[name] = benchmark::Counter(seconds * 1e6);
}

}  // namespace

static void BM_LoopTiming(benchmark::State& st, const BackendFactory& make_backend) {
  const double seconds = bench_seconds();
  const sim::RunSetup setup = bench_setup();
  const control::Trajectory traj = bench_trajectory();
  for (auto _ : st) {
    std::string label;
    auto controller = bench_controller(setup, &label);
    runtime::MonotonicClock clock;
    auto hw = make_backend(setup, clock);
    const runtime::SupervisorConfig safety(setup.nominal, setup.subject->rom);
    runtime::LogRing ring(8192);
    const std::string log_path = (std::filesystem::temp_directory_path() / "softankle_runtime_bench.csv").string();
    runtime::CsvRecordFile file(log_path);
    runtime::LogWriter writer(ring, file);
    runtime::RingSink sink(ring);
    runtime::LoopConfig cfg;
    cfg.duration_s = seconds;
    cfg.collect_timing = true;
    cfg.after_fault_s = -1.0;  // keep timing a vented loop rather than stop early
    cfg.geometry = setup.nominal.geometry;
    runtime::Loop loop(cfg, clock, *hw, *controller, safety, &traj, &sink);
    std::string err;
    if (!loop.prepare(&err)) {
      st.SkipWithError(err.c_str());
      return;
    }
    writer.start();  // before the real-time setup: the writer must not inherit SCHED_FIFO
    const runtime::RealtimeSetup rt = runtime::enable_realtime(true, 80);
    loop.run();
    if (rt.fifo) runtime::restore_normal_scheduling();
    writer.stop();
    std::filesystem::remove(log_path);

    const auto& s = loop.stats();
    const auto& jit = loop.jitter_histogram();
    const auto& lat = loop.latency_histogram();
    us_counter(st, "jitter_p50_us", jit.quantile(0.5));
    us_counter(st, "jitter_p99_us", jit.quantile(0.99));
    us_counter(st, "jitter_p999_us", jit.quantile(0.999));
    us_counter(st, "jitter_max_us", jit.max_s());
    us_counter(st, "latency_p50_us", lat.quantile(0.5));
    us_counter(st, "latency_p99_us", lat.quantile(0.99));
    us_counter(st, "latency_p999_us", lat.quantile(0.999));
    us_counter(st, "latency_max_us", lat.max_s());
    us_counter(st, "work_max_us", s.max_work_s);
    st.counters["cycles"] = static_cast<double>(s.cycles);
    st.counters["overruns"] = static_cast<double>(s.overruns);
    st.counters["missed"] = static_cast<double>(s.missed_deadlines);
    st.counters["log_drops"] = static_cast<double>(ring.dropped());
    st.counters["faults"] = static_cast<double>(s.faults);
    st.counters["mlock"] = rt.memory_locked ? 1.0 : 0.0;
    st.counters["fifo"] = rt.fifo ? 1.0 : 0.0;
    st.SetLabel(label + ", " + std::to_string(static_cast<int>(seconds)) + " s at 1 kHz" +
                (s.faults > 0 ? ", fault: " + std::string(loop.supervisor().fault_text()) : ""));
  }
}
BENCHMARK_CAPTURE(BM_LoopTiming, Sim, BackendFactory(sim_backend))
    ->Iterations(1)
    ->Unit(benchmark::kSecond)
    ->UseRealTime();

// One cycle (read, ABS-SMC, supervisor, write incl. the plant's RK4 step, record) in fast mode.
static void BM_CycleCompute_Sim(benchmark::State& st) {
  const sim::RunSetup setup = bench_setup();
  const control::Trajectory traj = bench_trajectory();
  std::string label;
  auto controller = bench_controller(setup, &label);
  runtime::SimulatedClock clock;
  runtime::SimBackend hw(setup, clock);
  runtime::LogRing ring(1 << 12);
  runtime::RingSink sink(ring);
  runtime::LoopConfig cfg;
  cfg.after_fault_s = -1.0;
  cfg.geometry = setup.nominal.geometry;
  runtime::Loop loop(cfg, clock, hw, *controller, runtime::SupervisorConfig(setup.nominal, setup.subject->rom), &traj,
                     &sink);
  if (!loop.prepare(nullptr)) {
    st.SkipWithError("prepare failed");
    return;
  }
  std::uint64_t k = 0;
  runtime::LogRecord taken[64];
  for (auto _ : st) {
    clock.sleep_until_ns(static_cast<std::int64_t>(k) * 1'000'000);
    loop.cycle(static_cast<double>(k) * 1e-3, 1e-3);
    ++k;
    if ((k & 63) == 0) ring.pop(taken, 64);  // what the writer thread would take (a copy, < 1 % of a cycle)
  }
  st.SetLabel(label + (loop.stats().faults > 0 ? ", fault: " + std::string(loop.supervisor().fault_text()) : ""));
}
BENCHMARK(BM_CycleCompute_Sim)->Unit(benchmark::kMicrosecond);

// The supervisor's check of one cycle, on the inputs of a real run (subject 1 on the paper's sine under
// abs-smc-bounded, one period of the sine replayed over and over): every rule evaluated, the command limited.
static void BM_SupervisorCheck(benchmark::State& st) {
  const sim::RunSetup setup = bench_setup();
  const control::Trajectory traj = bench_trajectory();
  std::string label;
  auto controller = bench_controller(setup, &label);
  struct Input {
    Measurements meas;
    control::Reference ref;
    control::ControlOutput ctrl;
    double t;
  };
  std::vector<Input> inputs;
  inputs.reserve(10000);
  {  // record what the loop gave its supervisor in 4 s of a run after the approach
    runtime::SimulatedClock clock;
    runtime::SimBackend hw(setup, clock);
    hw.configure();
    hw.activate();
    Measurements m;
    control::ControlOutput out;
    hw.read(&m);
    controller->reset(m);
    for (int k = 0; k < 12000; ++k) {
      const double t = k * 1e-3;
      const control::Reference ref = traj.evaluate(t);
      controller->step(m, ref, 1e-3, &out);
      if (k >= 2000) inputs.push_back({m, ref, out, t});  // 10 s after the approach: one period of the sine
      hw.write(out.command);
      clock.sleep_until_ns(static_cast<std::int64_t>(k + 1) * 1'000'000);
      hw.read(&m);
    }
  }
  runtime::Supervisor sup(runtime::SupervisorConfig(setup.nominal, setup.subject->rom));
  sup.reset(inputs.front().meas);
  runtime::SupervisorReport rep;
  std::size_t i = 0;
  double t_offset = 0.0;
  std::uint64_t seq_offset = 0;
  Measurements m;
  for (auto _ : st) {
    const Input& in = inputs[i];
    m = in.meas;
    m.t_s += t_offset;
    m.sequence += seq_offset;
    const runtime::SupervisorInput si{m, in.ref, in.ctrl, in.t + t_offset, 1e-3, false, true, 0};
    benchmark::DoNotOptimize(sup.check(si, &rep));
    if (++i == inputs.size()) {  // around again: the same inputs, later, from a fresh history (the loop's end and
      i = 0;                     // start differ by the tracking error and the noise, which would be a spike)
      t_offset += 10.0;
      seq_offset += inputs.size();
      st.PauseTiming();
      m = inputs.front().meas;
      m.t_s += t_offset;
      m.sequence += seq_offset;
      sup.reset(m);
      st.ResumeTiming();
    }
  }
  st.SetLabel(label + (sup.state() != runtime::SafetyState::kOk ? std::string(", fault: ") + sup.fault_text() : ""));
}
BENCHMARK(BM_SupervisorCheck)->Unit(benchmark::kMicrosecond)->Repetitions(5);

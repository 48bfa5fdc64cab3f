// The default `softankle reproduce` as a benchmark: wall time of the whole reproduction (16 runs, logs, figures,
// report) and its peak memory; also its parts. Figures in docs/performance.md (## Reproduce).
//   build/release/bench/reproduce_bench
#include <benchmark/benchmark.h>
#include <sys/resource.h>

#include <filesystem>

#include "softankle/config/loader.hpp"
#include "softankle/experiment/reproduce.hpp"
#include "softankle/experiment/simulate.hpp"

namespace {

namespace fs = std::filesystem;
using softankle::experiment::ReproduceOptions;

std::string bench_dir(const char* name) {
  const fs::path d = fs::temp_directory_path() / (std::string("softankle-reproduce-bench-") + name);
  fs::remove_all(d);
  return d.string();
}

double seconds(const timeval& t) { return static_cast<double>(t.tv_sec) + 1e-6 * static_cast<double>(t.tv_usec); }

// CPU time of this process (every thread) and of its finished children (gnuplot) [s]: unlike the wall time, it does
// not depend on what else the shared machine is running.
double cpu_seconds() {
  rusage self{}, children{};
  getrusage(RUSAGE_SELF, &self);
  getrusage(RUSAGE_CHILDREN, &children);
  return seconds(self.ru_utime) + seconds(self.ru_stime) + seconds(children.ru_utime) + seconds(children.ru_stime);
}

void run(benchmark::State& state, ReproduceOptions o) {
  const auto maker = softankle::config::default_controller_maker();
  for (auto _ : state) {
    const double cpu0 = cpu_seconds();
    const auto r = softankle::experiment::reproduce(o, maker);
    benchmark::DoNotOptimize(r.runs.data());
    state.counters["cpu_s"] = cpu_seconds() - cpu0;
    state.counters["runs"] = static_cast<double>(r.runs.size());
    state.counters["runs_wall_s"] = r.runs_wall_s;
    state.counters["figures_wall_s"] = r.figures_wall_s;
  }
  rusage self{};
  getrusage(RUSAGE_SELF, &self);
  state.counters["peak_rss_MB"] = static_cast<double>(self.ru_maxrss) / 1024.0;  // the process so far
  fs::remove_all(o.out_dir);
}

// What `softankle reproduce` does by default: 2 controllers x (step + sine + 5 subjects + disturbance).
void BM_ReproduceDefault(benchmark::State& state) {
  ReproduceOptions o;
  o.out_dir = bench_dir("default");
  run(state, o);
}
BENCHMARK(BM_ReproduceDefault)->Unit(benchmark::kSecond)->UseRealTime()->Iterations(1)->Repetitions(3);

// The 16 runs alone (no CSV logs, no figures): the simulation's share.
void BM_ReproduceRunsOnly(benchmark::State& state) {
  ReproduceOptions o;
  o.out_dir = bench_dir("runs");
  o.write_logs = false;
  o.figures = false;
  run(state, o);
}
BENCHMARK(BM_ReproduceRunsOnly)->Unit(benchmark::kSecond)->UseRealTime()->Iterations(1)->Repetitions(3);

// One 42-s run (sine with subject 1, ABS-SMC) on one thread, no files.
void BM_OneSineRun(benchmark::State& state) {
  ReproduceOptions o;
  o.out_dir = bench_dir("one");
  o.controllers = {"abs-smc"};
  o.subjects = {1};
  o.experiments = {softankle::experiment::Experiment::kSineSubject};
  o.write_logs = false;
  o.figures = false;
  o.jobs = 1;
  run(state, o);
}
BENCHMARK(BM_OneSineRun)->Unit(benchmark::kMillisecond)->UseRealTime()->Iterations(1)->Repetitions(3);

// The same run with its metrics computed on the fly and no per-cycle record kept (what a study's task does).
void BM_OneSineRunNoLog(benchmark::State& state) {
  softankle::experiment::SimulateRequest req;
  req.scenario_path = std::string(SOFTANKLE_SOURCE_DIR) + "/scenarios/sine-subject-1.yaml";
  req.controller = "abs-smc";
  req.keep_records = false;
  const auto maker = softankle::config::default_controller_maker();
  for (auto _ : state) {
    const auto out = softankle::experiment::simulate(req, maker);
    benchmark::DoNotOptimize(out.metrics.angle_me_deg.data());
    state.counters["cycles"] = static_cast<double>(out.stats.cycles);
    if (!out.completed()) state.SkipWithError("the supervisor stopped the run");
  }
}
BENCHMARK(BM_OneSineRunNoLog)->Unit(benchmark::kMillisecond)->UseRealTime()->Repetitions(5);

}  // namespace

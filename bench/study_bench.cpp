// What a study's user waits for (docs/performance.md, "Studies"): one task (a closed-loop 42-s run of the sine with
// subject 1, ABS-SMC, metrics on the fly and no per-cycle log) per second of one thread, and a local study of 32
// such tasks on 1 and 2 threads (the scaling from 1 to 2 cores).
//   build/release/bench/study_bench --benchmark_repetitions=3
#include <benchmark/benchmark.h>

#include <filesystem>
#include <fstream>
#include <string>

#include "softankle/config/loader.hpp"
#include "softankle/config/study.hpp"
#include "softankle/experiment/simulate.hpp"
#include "softankle/experiment/study.hpp"

using namespace softankle;

namespace {

// One study task as run_study runs it: its overrides (here one gain) and seed, no records kept.
void BM_StudyTaskThroughput(benchmark::State& st) {
  experiment::SimulateRequest req;
  req.scenario_path = std::string(SOFTANKLE_SOURCE_DIR) + "/scenarios/sine-subject-1.yaml";
  req.controller = "abs-smc";
  req.keep_records = false;
  req.has_seed_override = true;
  req.overrides = {{"controller.gains.k1", "[6, 6]"}};
  std::uint64_t seed = 1;
  for (auto _ : st) {
    req.seed_override = seed++;
    const auto out = experiment::simulate(req, config::default_controller_maker(req.overrides));
    benchmark::DoNotOptimize(out.metrics.angle_rmsd_deg.data());
  }
  st.SetItemsProcessed(static_cast<std::int64_t>(st.iterations()));
}
BENCHMARK(BM_StudyTaskThroughput)->Unit(benchmark::kMillisecond)->UseRealTime();

// A whole local study (32 tasks: 2 controllers x 4 k1 x 4 seeds of the sine with subject 1) into a fresh folder,
// on st.range(0) threads: tasks per second of wall time.
void BM_StudyLocal(benchmark::State& st) {
  namespace fs = std::filesystem;
  const fs::path dir = fs::temp_directory_path() / "softankle-study-bench";
  fs::create_directories(dir);
  const std::string file = (dir / "study.yaml").string();
  std::ofstream(file) << "name: bench\nscenarios: [sine-subject-1]\ncontrollers: [bs-smc, abs-smc]\n"
                         "grid:\n  - key: controller.gains.k1\n    values: [[4, 4], [6, 6], [8, 8], [12, 12]]\n"
                         "seeds: [1, 2, 3, 4]\n";
  const config::StudySpec spec = config::load_study(file);
  experiment::StudyOptions o;
  o.jobs = static_cast<unsigned>(st.range(0));
  int run = 0;
  for (auto _ : st) {
    st.PauseTiming();
    o.out_dir = (dir / ("out-" + std::to_string(run++))).string();
    fs::remove_all(o.out_dir);
    st.ResumeTiming();
    const auto out = experiment::run_study(spec, o);
    benchmark::DoNotOptimize(out.ran);
  }
  st.SetItemsProcessed(static_cast<std::int64_t>(st.iterations()) * static_cast<std::int64_t>(spec.task_count()));
  fs::remove_all(dir);
}
BENCHMARK(BM_StudyLocal)->Arg(1)->Arg(2)->Unit(benchmark::kSecond)->UseRealTime()->Iterations(1)->Repetitions(3);

}  // namespace

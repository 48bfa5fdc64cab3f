// What a lab waits for with `softankle identify` (docs/performance.md, "Identification"): the valves fitted to the
// steps and the PRBS protocol of the simulated robot (seed 1; 84 k samples fitted, 30 % held out), and the platform
// fitted to the roll and the friction protocol (seed 1, the weighed platform given), on 1 and 2 threads (the scaling
// of the Jacobian's threads).
//   build/ci/bench/identify_bench --benchmark_repetitions=3
#include <benchmark/benchmark.h>

#include <filesystem>
#include <string>

#include "softankle/config/loader.hpp"
#include "softankle/experiment/identify.hpp"
#include "softankle/experiment/simulate.hpp"

using namespace softankle;

namespace {

std::string protocol_log(const std::filesystem::path& dir, const std::string& name) {
  experiment::SimulateRequest req;
  req.scenario_path = std::string(SOFTANKLE_SOURCE_DIR) + "/scenarios/ident-" + name + ".yaml";
  req.out_dir = (dir / name).string();
  req.overwrite = true;
  (void)experiment::simulate(req, config::default_controller_maker());
  return req.out_dir + "/log.csv";
}

void BM_IdentifyValve(benchmark::State& st) {
  const auto dir = std::filesystem::temp_directory_path() / "softankle-identify-bench";
  std::filesystem::create_directories(dir);
  experiment::IdentifyRequest req;
  req.logs = {protocol_log(dir, "valve-steps"), protocol_log(dir, "valve-prbs")};
  req.threads = static_cast<int>(st.range(0));
  std::size_t samples = 0;
  for (auto _ : st) {
    const auto r = experiment::identify(req);
    samples = r.fit_samples;
    benchmark::DoNotOptimize(r.residual_sigma);
  }
  st.counters["samples"] = static_cast<double>(samples);
  std::filesystem::remove_all(dir);
}
BENCHMARK(BM_IdentifyValve)->Arg(1)->Arg(2)->Unit(benchmark::kSecond)->UseRealTime()->Iterations(1);

void BM_IdentifyPlatform(benchmark::State& st) {
  const auto dir = std::filesystem::temp_directory_path() / "softankle-identify-platform-bench";
  std::filesystem::create_directories(dir);
  experiment::IdentifyRequest req;
  req.logs = {protocol_log(dir, "roll-triangle"), protocol_log(dir, "friction")};
  req.model = "muscle,hysteresis,friction";
  req.mass_kg = 1.725;  // the simulated robot's platform (config/truth.yaml: 1.15 x 1.5 kg), as weighed
  req.com_mm = Vec3(5.0, 0.0, 30.0);
  req.threads = static_cast<int>(st.range(0));
  int iterations = 0;
  for (auto _ : st) {
    const auto r = experiment::identify(req);
    iterations = r.iterations;
    benchmark::DoNotOptimize(r.residual_sigma);
  }
  st.counters["lm_iterations"] = static_cast<double>(iterations);
  std::filesystem::remove_all(dir);
}
BENCHMARK(BM_IdentifyPlatform)->Arg(1)->Arg(2)->Unit(benchmark::kSecond)->UseRealTime()->Iterations(1);

}  // namespace


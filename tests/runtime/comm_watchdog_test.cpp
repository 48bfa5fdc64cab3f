// The comm watchdog's period, configurable for a run (RunRequest::comm_timeout_ms, `run --comm-timeout-ms`): the
// accepted range and its errors, that the value reaches the supervisor (samples dropped on purpose), and that
// summary.json says what was used.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <limits>
#include <nlohmann/json.hpp>
#include <string>

#include "runtime/runtime_test_support.hpp"
#include "softankle/core/error.hpp"
#include "softankle/experiment/run.hpp"
#include "softankle/runtime/loop.hpp"
#include "softankle/runtime/sim_backend.hpp"

namespace softankle::runtime {
namespace {

using experiment::comm_watchdog_periods;
using experiment::RunOutcome;
using experiment::RunRequest;

std::string error_of(double ms, double period) {
  try {
    comm_watchdog_periods(ms, period);
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

TEST(CommWatchdogPeriod, AcceptedRangeAndClearErrors) {
  EXPECT_EQ(comm_watchdog_periods(0.0, 1e-3), -1) << "0: the supervisor's default";
  EXPECT_EQ(comm_watchdog_periods(2.0, 1e-3), 2);
  EXPECT_EQ(comm_watchdog_periods(5.0, 1e-3), 5);
  EXPECT_EQ(comm_watchdog_periods(15.0, 1e-3), 15);
  EXPECT_EQ(comm_watchdog_periods(20.0, 1e-3), 20);
  EXPECT_EQ(comm_watchdog_periods(15.5, 1e-3), 15) << "whole periods, rounded down";
  EXPECT_EQ(comm_watchdog_periods(20.0, 1e-2), 2) << "100 Hz";
  for (const double bad : {1.99, 20.01, -5.0, 1e9, std::numeric_limits<double>::quiet_NaN(),
                           std::numeric_limits<double>::infinity()}) {
    const std::string e = error_of(bad, 1e-3);
    EXPECT_NE(e.find("--comm-timeout-ms = "), std::string::npos) << bad << ": " << e;
    EXPECT_NE(e.find("expected 2 to 20 ms"), std::string::npos) << bad << ": " << e;
  }
  EXPECT_NE(error_of(5.0, 1e-2).find("at least one control period (10 ms)"), std::string::npos) << error_of(5.0, 1e-2);
}

/// Cycles of a loop on the simulated robot whose samples are dropped `dropped` times in a row; the safety state.
SafetyState after_dropping(int dropped, int comm_periods) {
  const sim::RunSetup setup = testing::make_setup();
  SimulatedClock clock;
  SimBackend hw(setup, clock);
  testing::FixedVoltageController ctrl(Vec3::Constant(1.0));
  SupervisorConfig sup(setup.nominal, model::RangeOfMotion{});
  sup.tracking_error_limit_rad = 0.0;
  if (comm_periods >= 0) sup.comm_max_lost_cycles = comm_periods;
  LoopConfig cfg;
  cfg.after_fault_s = 0.0;
  Loop loop(cfg, clock, hw, ctrl, sup);
  EXPECT_TRUE(loop.prepare(nullptr));
  auto cycle = [&](int k) {
    clock.sleep_until_ns(static_cast<std::int64_t>(k) * 1'000'000);
    loop.cycle(k * 1e-3, 1e-3);
  };
  for (int k = 0; k < 10; ++k) cycle(k);
  hw.drop_samples(static_cast<std::uint32_t>(dropped));
  for (int k = 10; k < 10 + dropped + 5; ++k) cycle(k);
  const SafetyState st = loop.supervisor().state();
  if (st != SafetyState::kOk) {
    EXPECT_EQ(std::string(loop.supervisor().fault_text()).rfind("comm-watchdog", 0), 0u)
        << loop.supervisor().fault_text();
  }
  return st;
}

TEST(CommWatchdogPeriod, TheValueReachesTheSupervisor) {
  EXPECT_EQ(after_dropping(5, -1), SafetyState::kOk) << "default: 5 periods ridden through";
  EXPECT_NE(after_dropping(6, -1), SafetyState::kOk) << "default: the sixth faults";
  EXPECT_EQ(after_dropping(12, 12), SafetyState::kOk) << "12 periods configured: 12 ridden through";
  EXPECT_NE(after_dropping(13, 12), SafetyState::kOk);
  EXPECT_NE(after_dropping(3, 2), SafetyState::kOk) << "the shortest: 2 periods";
}

TEST(CommWatchdogPeriod, RunChecksItAndReportsItInTheSummary) {
  namespace fs = std::filesystem;
  const fs::path dir = fs::temp_directory_path() / ("softankle_comm_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  RunRequest req;
  req.scenario_path = std::string(SOFTANKLE_SOURCE_DIR) + "/scenarios/open-loop-steps.yaml";
  req.fast = true;
  req.duration_s = 0.05;
  req.out_dir = (dir / "out").string();
  const ControllerMaker none = [](const std::string&, const std::string&, const sim::RunSetup&) {
    return std::unique_ptr<control::Controller>();
  };
  for (const double bad : {1.0, 25.0, std::numeric_limits<double>::quiet_NaN()}) {
    req.comm_timeout_ms = bad;
    EXPECT_THROW(experiment::run(req, none, experiment::default_backends()), Error) << bad;
  }
  EXPECT_FALSE(fs::exists(req.out_dir)) << "refused before anything was written";
  req.comm_timeout_ms = 15.0;
  const RunOutcome out = experiment::run(req, none, experiment::default_backends());
  std::ifstream f(out.summary_path);
  const nlohmann::json j = nlohmann::json::parse(f);
  EXPECT_EQ(j["comm_watchdog_periods"].get<int>(), 15);
  req.comm_timeout_ms = 0.0;
  req.overwrite = true;
  const RunOutcome def = experiment::run(req, none, experiment::default_backends());
  std::ifstream g(def.summary_path);
  EXPECT_EQ(nlohmann::json::parse(g)["comm_watchdog_periods"].get<int>(), 5);
  fs::remove_all(dir);
}

TEST(CommWatchdogPeriod, TheCommandLineRefusesValuesOutOfRange) {
  const std::string cli = SOFTANKLE_CLI;
  if (cli.empty()) GTEST_SKIP() << "the command line is not built";
  const std::string scenario = std::string(SOFTANKLE_SOURCE_DIR) + "/scenarios/open-loop-steps.yaml";
  const std::filesystem::path dir =
      std::filesystem::temp_directory_path() / ("softankle_comm_cli_" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  const std::string out = (dir / "out.txt").string();
  for (const char* v : {"1", "30", "nan", "abc"}) {
    const std::string cmd = cli + " run " + scenario + " --fast --duration 0.01 --out " + (dir / "run").string() +
                            " --comm-timeout-ms " + v + " >" + out + " 2>&1";
    const int status = std::system(cmd.c_str());
    std::ifstream f(out);
    const std::string text((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
    EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 2) << v << ": " << text;
    EXPECT_NE(text.find("comm"), std::string::npos) << v << ": the message names the option: " << text;
  }
  EXPECT_FALSE(std::filesystem::exists(dir / "run"));
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace softankle::runtime

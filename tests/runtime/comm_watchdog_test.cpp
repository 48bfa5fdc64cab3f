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
#include "softankle/runtime/loop.hpp"
#include "softankle/runtime/run.hpp"
#include "softankle/runtime/safety_filter.hpp"
#include "softankle/runtime/sim_backend.hpp"

namespace softankle::runtime {
namespace {

std::string error_of(double ms, double period) {
  try {
    comm_watchdog_periods(ms, period);
  } catch (const std::invalid_argument& e) {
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
    EXPECT_NE(e.find("accepted 2 to 20 ms"), std::string::npos) << bad << ": " << e;
  }
  EXPECT_NE(error_of(5.0, 1e-2).find("shorter than one control period"), std::string::npos) << error_of(5.0, 1e-2);
}

/// Cycles of a loop on the simulated robot whose samples are dropped `dropped` times in a row; the safety state.
SafetyLevel after_dropping(int dropped, int comm_periods) {
  const sim::RunSetup setup = testing::make_setup();
  SimBackend hw(setup);
  testing::FixedVoltageController ctrl(Vec3::Constant(1.0));
  std::unique_ptr<SafetyFilter> filter =
      make_safety_filter(setup.nominal, model::RangeOfMotion{}, false, comm_periods);
  LoopConfig cfg;
  cfg.realtime = false;
  cfg.after_fault_s = 0.0;
  Loop loop(cfg, hw, ctrl, *filter);
  EXPECT_TRUE(loop.prepare(nullptr));
  for (int k = 0; k < 10; ++k) loop.cycle(k * 1e-3, 1e-3);
  hw.drop_samples(static_cast<std::uint32_t>(dropped));
  for (int k = 10; k < 10 + dropped + 5; ++k) loop.cycle(k * 1e-3, 1e-3);
  if (filter->state() != SafetyLevel::kOk) {
    EXPECT_EQ(std::string(filter->fault_name()).rfind("comm-watchdog", 0), 0u) << filter->fault_name();
  }
  return filter->state();
}

TEST(CommWatchdogPeriod, TheValueReachesTheSupervisor) {
  EXPECT_EQ(after_dropping(5, -1), SafetyLevel::kOk) << "default: 5 periods ridden through";
  EXPECT_NE(after_dropping(6, -1), SafetyLevel::kOk) << "default: the sixth faults";
  EXPECT_EQ(after_dropping(12, 12), SafetyLevel::kOk) << "12 periods configured: 12 ridden through";
  EXPECT_NE(after_dropping(13, 12), SafetyLevel::kOk);
  EXPECT_NE(after_dropping(3, 2), SafetyLevel::kOk) << "the shortest: 2 periods";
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
  const experiment::ControllerMaker none = [](const std::string&, const std::string&, const sim::RunSetup&) {
    return std::unique_ptr<control::Controller>();
  };
  for (const double bad : {1.0, 25.0, std::numeric_limits<double>::quiet_NaN()}) {
    req.comm_timeout_ms = bad;
    EXPECT_THROW(run(req, none, default_backends()), std::invalid_argument) << bad;
  }
  EXPECT_FALSE(fs::exists(req.out_dir)) << "refused before anything was written";
  req.comm_timeout_ms = 15.0;
  const RunOutcome out = run(req, none, default_backends());
  std::ifstream f(out.summary_path);
  const nlohmann::json j = nlohmann::json::parse(f);
  EXPECT_EQ(j["comm_watchdog_periods"].get<int>(), 15);
  req.comm_timeout_ms = 0.0;
  const RunOutcome def = run(req, none, default_backends());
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

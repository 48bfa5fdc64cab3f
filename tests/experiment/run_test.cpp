// `softankle run` (src/experiment/run.cpp and the command line): open and closed loop in fast mode, bad input refused
// before anything moves, backends by scheme, a fault ending a run with its report, and the command line itself:
// SIGINT is a protective stop that leaves a complete log and vented valves, bad input exits with 2.
#include <fcntl.h>
#include <sched.h>
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <sstream>
#include <thread>

#include "runtime/runtime_test_support.hpp"
#include "softankle/config/loader.hpp"
#include "softankle/core/error.hpp"
#include "softankle/experiment/run.hpp"
#include "softankle/experiment/simulate.hpp"
#include "softankle/runtime/loop.hpp"
#include "softankle/runtime/sim_backend.hpp"

namespace softankle::experiment {
namespace {

using runtime::CsvLog;
using runtime::HardwareInterface;
using runtime::kLoopFlagStopping;
using runtime::Loop;
using runtime::read_log_csv;
using runtime::SimBackend;
using runtime::StopReason;

namespace fs = std::filesystem;

fs::path temp_dir(const std::string& name) {
  const fs::path d = fs::temp_directory_path() / ("softankle_run_" + name + "_" + std::to_string(::getpid()));
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

const std::string kShippedOpenLoop = std::string(SOFTANKLE_SOURCE_DIR) + "/scenarios/open-loop-steps.yaml";

// Gentle open-loop profiles (slow ramps that the supervisor lets through), written for each test.
const char* kGentleOpenLoop = R"(name: runtime-gentle
duration_s: 2.0
seed: 2
open_loop:
  mode: pressure
  muscles:
    - {kind: ramp, start_s: 0.5, end_s: 1.5, from: 1.2, to: 1.5}
    - {kind: constant, value: 1.3}
    - {kind: constant, value: 1.3}
)";

std::string write_file(const fs::path& p, const std::string& text) {
  std::ofstream f(p);
  f << text;
  return p.string();
}

const char* kHoldScenario = R"(name: runtime-hold
duration_s: 1.0
seed: 3
trajectory:
  kind: hold
  pose_deg: [0, 0]
controller: test-pd
)";

runtime::ControllerMaker test_maker() {
  return [](const std::string& name, const std::string&, const sim::RunSetup& setup)
             -> std::unique_ptr<control::Controller> {
    if (name != "test-pd") throw std::invalid_argument("unknown controller " + name);
    return std::make_unique<runtime::testing::ActuatorPd>(setup.nominal.geometry);
  };
}

nlohmann::json read_json(const std::string& path) {
  std::ifstream f(path);
  return nlohmann::json::parse(f);
}

std::size_t col(const CsvLog& log, const char* name) {
  const int c = log.column(name);
  EXPECT_GE(c, 0) << name;
  return static_cast<std::size_t>(c);
}

TEST(Run, OpenLoopScenarioInFastMode) {
  const fs::path dir = temp_dir("open");
  RunRequest req;
  req.scenario_path = write_file(dir / "gentle.yaml", kGentleOpenLoop);
  req.out_dir = (dir / "out").string();
  req.fast = true;
  req.duration_s = 1.5;
  const RunOutcome out = run(req, test_maker(), default_backends());
  EXPECT_EQ(out.reason, StopReason::kDuration);
  EXPECT_EQ(out.controller, "open-loop");
  EXPECT_EQ(out.stats.cycles, 1800u);
  EXPECT_EQ(out.ring_dropped, 0u) << "fast mode waits for the writer";
  const CsvLog log = read_log_csv(out.log_path);
  ASSERT_EQ(log.rows.size(), out.stats.cycles) << "the log is complete";
  EXPECT_EQ(log.incomplete_lines, 0u);
  // The scenario's profile: muscle 1 at 1.2 bar until 0.5 s, then a ramp to 1.5 bar at 1.5 s.
  EXPECT_NEAR(log.rows[300][col(log, "p1_cmd_bar")], 1.2, 1e-6);
  EXPECT_NEAR(log.rows[1000][col(log, "p1_cmd_bar")], 1.35, 1e-6);
  EXPECT_NEAR(log.rows[1000][col(log, "p2_cmd_bar")], 1.3, 1e-6);
  EXPECT_EQ(log.rows.back()[col(log, "vent")], 1.0);
  const nlohmann::json j = read_json(out.summary_path);
  EXPECT_EQ(j["stop_reason"], "end of the run");
  EXPECT_EQ(j["mode"], "fast");
  EXPECT_EQ(j["cycles"], 1800);
  EXPECT_LE(j["stop"]["ramp_s"].get<double>(), 0.3);
  EXPECT_GE(j["hardware"]["reads"].get<std::uint64_t>(), 1800u);
  EXPECT_EQ(j["hardware"]["write_failures"].get<std::uint64_t>(), 0u);
  EXPECT_FALSE(j.contains("link")) << "the in-process robot has no link";
  EXPECT_FALSE(out.link.has_value());
  EXPECT_FALSE(fs::exists(dir / "out" / "fault_report.json"));
  EXPECT_TRUE(j["completed"].get<bool>());
  EXPECT_EQ(j["supervisor"]["state"], "ok");
  EXPECT_TRUE(j["log"]["complete"].get<bool>());
  fs::remove_all(dir);
}

TEST(Run, ClosedLoopWithTheControllerOfTheScenario) {
  const fs::path dir = temp_dir("closed");
  RunRequest req;
  req.scenario_path = write_file(dir / "hold.yaml", kHoldScenario);
  req.out_dir = (dir / "out").string();
  req.fast = true;
  const RunOutcome out = run(req, test_maker(), default_backends());
  EXPECT_EQ(out.reason, StopReason::kDuration);
  EXPECT_EQ(out.controller, "test-pd");
  const CsvLog log = read_log_csv(out.log_path);
  ASSERT_EQ(log.rows.size(), 1300u);
  EXPECT_DOUBLE_EQ(log.rows[600][col(log, "theta_d_deg")], 0.0);
  EXPECT_LT(rad2deg(out.stats.max_abs_error_rad), 5.0) << "the loop is closed";
  fs::remove_all(dir);
}

TEST(Run, BadInputIsRefusedBeforeAnythingMoves) {
  const fs::path dir = temp_dir("bad");
  RunRequest req;
  req.scenario_path = kShippedOpenLoop;
  req.out_dir = (dir / "out").string();
  req.fast = true;
  auto expect_invalid = [&](RunRequest r, const std::string& needle) {
    try {
      run(r, test_maker(), default_backends());
      ADD_FAILURE() << "no error for " << needle;
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
    }
  };
  RunRequest r = req;
  r.backend = "can://can0";
  expect_invalid(r, "not an available backend");
  r = req;
  r.backend = "serial";
  expect_invalid(r, "one of: sim");
  r = req;
  r.out_dir = "";
  expect_invalid(r, "--out");
  r = req;
  r.rate_hz = 50.0;
  expect_invalid(r, "100 to 10000 Hz");
  // --fast is for the in-process robot only.
  BackendMakers with_udp = default_backends();
  with_udp["udp"] = [](const std::string&, const sim::RunSetup&, runtime::Clock&, const control::Trajectory*) {
    return std::unique_ptr<HardwareInterface>();
  };
  r = req;
  r.backend = "udp://127.0.0.1:9";
  EXPECT_THROW(run(r, test_maker(), with_udp), Error);
  // --controller with an open-loop scenario; a closed-loop scenario without a controller.
  r = req;
  r.controller = "test-pd";
  EXPECT_THROW(run(r, test_maker(), default_backends()), softankle::Error);
  std::string no_ctrl = kHoldScenario;
  no_ctrl.erase(no_ctrl.find("controller:"));
  r = req;
  r.scenario_path = write_file(dir / "noctrl.yaml", no_ctrl);
  EXPECT_THROW(run(r, test_maker(), default_backends()), softankle::Error);
  EXPECT_FALSE(fs::exists(dir / "out" / "log.csv")) << "nothing ran";
  EXPECT_EQ(backend_scheme("sim"), "sim");
  EXPECT_EQ(backend_scheme("udp://h:1"), "udp");
  EXPECT_EQ(backend_scheme("://x"), "");
  fs::remove_all(dir);
}

TEST(Run, BackendsAreChosenByScheme) {
  const fs::path dir = temp_dir("scheme");
  BackendMakers makers = default_backends();
  std::string seen;
  makers["test"] = [&seen](const std::string& spec, const sim::RunSetup& setup, runtime::Clock& clock,
                           const control::Trajectory*) {
    seen = spec;
    return std::make_unique<SimBackend>(setup, clock);
  };
  RunRequest req;
  req.scenario_path = write_file(dir / "gentle.yaml", kGentleOpenLoop);
  req.out_dir = (dir / "out").string();
  req.fast = false;  // real time, 0.1 s
  req.realtime_setup = false;
  req.duration_s = 0.1;
  req.backend = "test://bench-42";
  bool started = false, ended = false;
  int statuses = 0;
  RunHooks hooks;
  hooks.on_start = [&](Loop&) { started = true; };
  hooks.on_end = [&] { ended = true; };
  hooks.on_status = [&](const RunStatus& s) {
    ++statuses;
    EXPECT_TRUE(std::isfinite(s.pressure_bar.sum()));
  };
  const RunOutcome out = run(req, test_maker(), makers, hooks);
  EXPECT_EQ(seen, "test://bench-42");
  EXPECT_EQ(out.backend, "test://bench-42");
  EXPECT_TRUE(started);
  EXPECT_TRUE(ended);
  EXPECT_GE(statuses, 1) << "at least the final status";
  EXPECT_FALSE(out.realtime_message.empty());
  // Real time on a shared machine: the supervisor may stop a stalled loop, so the reason is not asserted; the log
  // is complete either way.
  EXPECT_EQ(read_log_csv(out.log_path).rows.size(), out.stats.cycles);
  fs::remove_all(dir);
}

// The tasks (threads) of this process and their CPU masks.
std::map<pid_t, std::vector<int>> task_cpus() {
  std::map<pid_t, std::vector<int>> out;
  for (const auto& e : fs::directory_iterator("/proc/self/task")) {
    const pid_t tid = static_cast<pid_t>(std::stol(e.path().filename().string()));
    cpu_set_t set;
    CPU_ZERO(&set);
    if (sched_getaffinity(tid, sizeof set, &set) != 0) continue;  // ended meanwhile
    std::vector<int>& cpus = out[tid];
    for (int c = 0; c < CPU_SETSIZE; ++c) {
      if (CPU_ISSET(c, &set)) cpus.push_back(c);
    }
  }
  return out;
}

TEST(Run, ALoopCpuIsTheLoopThreadsAloneAndGivenBackAfterTheRun) {
  const std::vector<int> before = runtime::thread_cpus();
  if (before.size() < 2) GTEST_SKIP() << "one CPU: none to give the loop alone";
  EXPECT_NO_THROW(runtime::check_loop_cpu(-1)) << "-1: no CPU asked for";
  EXPECT_THROW(runtime::check_loop_cpu(-2), softankle::Error);
  try {
    runtime::check_loop_cpu(CPU_SETSIZE + 5, "--cpu");
    ADD_FAILURE() << "a CPU that does not exist was accepted";
  } catch (const softankle::Error& e) {
    EXPECT_NE(std::string(e.what()).find("--cpu"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find(std::to_string(before.front())), std::string::npos) << "lists the CPUs";
  }

  const int cpu = before.back();
  const fs::path dir = temp_dir("cpu");
  RunRequest req;
  req.scenario_path = write_file(dir / "gentle.yaml", kGentleOpenLoop);
  req.out_dir = (dir / "out").string();
  req.fast = false;  // real time, 0.2 s
  req.realtime_setup = false;
  req.duration_s = 0.2;
  req.cpu = cpu;
  const auto tasks_before = task_cpus();
  std::map<pid_t, std::vector<int>> during;
  std::vector<int> loop_cpus;
  pid_t loop_tid = 0;
  RunHooks hooks;
  hooks.on_status = [](const RunStatus&) {};  // the status thread too
  hooks.on_start = [&](Loop&) {  // on the loop's thread, just before its first cycle
    loop_tid = static_cast<pid_t>(gettid());
    loop_cpus = runtime::thread_cpus();
    during = task_cpus();
  };
  const RunOutcome out = run(req, test_maker(), default_backends(), hooks);
  EXPECT_EQ(loop_cpus, std::vector<int>{cpu});
  {  // the cycles' compute time: median and 99th percentile from the loop's histogram, within the mean's extremes
    const auto sj = nlohmann::json::parse(out.summary_json);
    const double median = sj.at("median_cycle_work_us"), p99 = sj.at("p99_cycle_work_us");
    EXPECT_GT(median, 0.0);
    EXPECT_LE(median, p99);
    EXPECT_LE(p99, sj.at("max_cycle_work_us").get<double>());
    EXPECT_LT(median, 1e3) << "a cycle's compute is microseconds";
  }
  EXPECT_NE(out.realtime_message.find("CPU " + std::to_string(cpu)), std::string::npos) << out.realtime_message;
  int started = 0;
  for (const auto& [tid, cpus] : during) {
    if (tid == loop_tid || tasks_before.count(tid) != 0) continue;  // the loop, and threads older than the run
    ++started;
    EXPECT_EQ(std::count(cpus.begin(), cpus.end(), cpu), 0) << "a thread of the run on the loop's CPU";
    EXPECT_FALSE(cpus.empty());
  }
  EXPECT_GE(started, 2) << "the log writer and the status thread";
  EXPECT_EQ(runtime::thread_cpus(), before) << "the calling thread's CPUs given back";
  EXPECT_EQ(read_log_csv(out.log_path).rows.size(), out.stats.cycles);

  // As the console runs a session: the run's thread was started under a reservation of the same CPU (so its mask
  // leaves the CPU out); the loop still takes it, and the thread gets its mask back after the run.
  {
    const runtime::CpuReservation outer(cpu);
    std::vector<int> rest = before;
    rest.erase(std::find(rest.begin(), rest.end(), cpu));
    EXPECT_EQ(runtime::thread_cpus(), rest);
    std::vector<int> inner_loop, inner_after;
    std::string inner_error;
    std::thread t([&] {
      RunRequest r2 = req;
      r2.out_dir = (dir / "inner").string();
      RunHooks h2;
      h2.on_start = [&](Loop&) { inner_loop = runtime::thread_cpus(); };
      try {
        run(r2, test_maker(), default_backends(), h2);
      } catch (const std::exception& e) {
        inner_error = e.what();
      }
      inner_after = runtime::thread_cpus();
    });
    t.join();
    EXPECT_EQ(inner_error, "");
    EXPECT_EQ(inner_loop, std::vector<int>{cpu});
    EXPECT_EQ(inner_after, rest);
  }
  EXPECT_EQ(runtime::thread_cpus(), before);

  // An unknown CPU is refused before anything moves.
  req.cpu = CPU_SETSIZE + 5;
  req.out_dir = (dir / "out2").string();
  EXPECT_THROW(run(req, test_maker(), default_backends()), softankle::Error);
  EXPECT_FALSE(fs::exists(dir / "out2" / "log.csv"));
  fs::remove_all(dir);
}

TEST(Run, StopRequestedAtTheStartStillLeavesACompleteLog) {
  const fs::path dir = temp_dir("stop");
  RunRequest req;
  req.scenario_path = write_file(dir / "gentle.yaml", kGentleOpenLoop);
  req.out_dir = (dir / "out").string();
  req.fast = true;
  RunHooks hooks;
  hooks.on_start = [](Loop& loop) { loop.request_stop(); };
  const RunOutcome out = run(req, test_maker(), default_backends(), hooks);
  EXPECT_EQ(out.reason, StopReason::kRequested);
  EXPECT_EQ(out.stats.cycles, 300u) << "the ramp, then the vent";
  const CsvLog log = read_log_csv(out.log_path);
  EXPECT_EQ(log.rows.size(), 300u);
  EXPECT_EQ(log.rows.back()[col(log, "vent")], 1.0);
  fs::remove_all(dir);
}

TEST(Run, FaultEndsTheRunWithAReport) {
  const fs::path dir = temp_dir("fault");
  const std::string scenario = std::string(kHoldScenario) +
                               "sensor_faults:\n  - {channel: theta, kind: nan, start_s: 0.3}\n";
  RunRequest req;
  req.scenario_path = write_file(dir / "nan.yaml", scenario);
  req.out_dir = (dir / "out").string();
  req.fast = true;
  const RunOutcome out = run(req, test_maker(), default_backends());
  EXPECT_EQ(out.reason, StopReason::kFault);
  EXPECT_FALSE(out.fault.empty());
  ASSERT_EQ(out.fault_reports.size(), 1u);
  EXPECT_TRUE(fs::exists(dir / "out" / "fault_report.csv"));
  const nlohmann::json rep = read_json(out.fault_reports[0]);
  EXPECT_EQ(rep["fault"], out.fault);
  EXPECT_EQ(rep["rule"], "nonfinite-measurement");
  // The detection's time and cycle, and the vent's, each its own (the report once gave the vent's as the fault's).
  EXPECT_NEAR(rep["detected_t_s"].get<double>(), 0.3, 1.5e-3) << "the sample after the NaN's onset";
  EXPECT_EQ(rep["detected_cycle"].get<std::uint64_t>(), out.stats.first_fault.detect_cycle);
  EXPECT_GT(rep["vented_t_s"].get<double>(), rep["detected_t_s"].get<double>() + 0.2) << "after the ramp-down";
  EXPECT_LE(rep["vented_t_s"].get<double>(), rep["detected_t_s"].get<double>() + 0.3) << "within 300 ms";
  EXPECT_EQ(out.supervisor.rule, "nonfinite-measurement");
  EXPECT_NEAR(out.supervisor.t_s, rep["detected_t_s"].get<double>(), 1e-12);
  const CsvLog log = read_log_csv(out.log_path);
  EXPECT_EQ(log.rows.back()[col(log, "vent")], 1.0);
  EXPECT_EQ(log.text.back()[col(log, "hw_state")], "faulted");
  const nlohmann::json j = read_json(out.summary_path);
  EXPECT_EQ(j["stop_reason"], "fault");
  EXPECT_FALSE(j["completed"].get<bool>());
  EXPECT_EQ(j["supervisor"]["rule"], "nonfinite-measurement");
  fs::remove_all(dir);
}

TEST(Run, AnOutputDirectoryAnEarlierRunUsedIsRefusedOrClearedWithOverwrite) {
  // An earlier faulted run left its fault report there: a clean run must not end up beside it.
  const fs::path dir = temp_dir("reuse");
  const std::string faulty = write_file(dir / "nan.yaml", std::string(kHoldScenario) +
                                        "sensor_faults:\n  - {channel: theta, kind: nan, start_s: 0.3}\n");
  const std::string clean = write_file(dir / "hold.yaml", kHoldScenario);
  RunRequest req;
  req.scenario_path = faulty;
  req.out_dir = (dir / "out").string();
  req.fast = true;
  ASSERT_EQ(run(req, test_maker(), default_backends()).reason, StopReason::kFault);
  ASSERT_TRUE(fs::exists(dir / "out" / "fault_report.json"));
  req.scenario_path = clean;
  try {
    run(req, test_maker(), default_backends());
    ADD_FAILURE() << "ran into a used directory";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("not empty"), std::string::npos) << e.what();
  }
  EXPECT_TRUE(fs::exists(dir / "out" / "fault_report.json")) << "refused: nothing touched";
  req.overwrite = true;
  const RunOutcome out = run(req, test_maker(), default_backends());
  EXPECT_EQ(out.reason, StopReason::kDuration);
  EXPECT_FALSE(fs::exists(dir / "out" / "fault_report.json")) << "the old report is gone with --overwrite";
  EXPECT_FALSE(fs::exists(dir / "out" / "fault_report.csv"));
  fs::remove_all(dir);
}

// ---- the command line -------------------------------------------------------------------------------------------

struct Child {
  pid_t pid = -1;
  std::string out_file;
};

Child spawn_cli(const std::vector<std::string>& args, const fs::path& dir) {
  Child c;
  c.out_file = (dir / "stdout.txt").string();
  c.pid = ::fork();
  if (c.pid == 0) {
    const int fd = ::open(c.out_file.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    ::dup2(fd, STDOUT_FILENO);
    ::dup2(fd, STDERR_FILENO);
    std::vector<char*> argv;
    std::string exe = SOFTANKLE_CLI;
    argv.push_back(exe.data());
    std::vector<std::string> copy = args;
    for (auto& a : copy) argv.push_back(a.data());
    argv.push_back(nullptr);
    ::execv(exe.c_str(), argv.data());
    ::_exit(127);
  }
  return c;
}

int wait_exit(pid_t pid) {
  int status = 0;
  if (::waitpid(pid, &status, 0) != pid) return -1;
  return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
}

std::string slurp(const std::string& path) {
  std::ifstream f(path);
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

TEST(RunCommand, SigintIsAProtectiveStopWithACompleteLog) {
  if (std::string(SOFTANKLE_CLI).empty()) GTEST_SKIP() << "command line not built";
  const fs::path dir = temp_dir("sigint");
  const fs::path out = dir / "out";
  const std::string scenario = write_file(dir / "gentle.yaml", kGentleOpenLoop);
  // With the real-time setup it asks for (granted or not: it runs on either way).
  Child c = spawn_cli({"run", scenario, "--out", out.string(), "--duration", "120", "--quiet"}, dir);
  ASSERT_GT(c.pid, 0);
  std::size_t lines = 0;
  for (int i = 0; i < 400 && lines < 400; ++i) {  // about half a second of run, bounded wait
    std::this_thread::sleep_for(std::chrono::milliseconds(25));
    std::ifstream f(out / "log.csv");
    std::string l;
    lines = 0;
    while (std::getline(f, l)) ++lines;
  }
  ASSERT_GE(lines, 400u) << slurp(c.out_file);
  ASSERT_EQ(::kill(c.pid, SIGINT), 0);
  const int rc = wait_exit(c.pid);
  const std::string text = slurp(c.out_file);
  const CsvLog log = read_log_csv((out / "log.csv").string());
  const nlohmann::json j = read_json((out / "summary.json").string());
  // Whatever happened, the log is complete and the valves were vented in the last cycle.
  EXPECT_EQ(log.incomplete_lines, 0u);
  ASSERT_EQ(log.rows.size(), j["cycles"].get<std::size_t>()) << "every cycle is in the log";
  EXPECT_EQ(log.rows.back()[col(log, "vent")], 1.0) << "the last cycle vented";
  if (rc == 1 && j["stop_reason"] == "fault") {
    // A loaded machine can stall the loop past the supervisor's timing rules: that stop is right, but it is not
    // the one this test is about.
    const std::string fault = j.value("fault", "");
    ASSERT_TRUE(fault.rfind("loop-overrun", 0) == 0 || fault.rfind("comm-watchdog", 0) == 0 ||
                fault.rfind("timing", 0) == 0)
        << fault;
    GTEST_SKIP() << "the machine stalled the loop (" << fault << "); log complete and vented";
  }
  EXPECT_EQ(rc, 0) << text;
  EXPECT_NE(text.find("protective stop (SIGINT)"), std::string::npos) << text;
  EXPECT_NE(text.find("valves vented"), std::string::npos) << text;
  EXPECT_EQ(j["stop_reason"], "stop requested");
  EXPECT_GT(j["stop"]["ramp_s"].get<double>(), 0.0);  // its length is wall-clock time: not asserted here
  // From the stop on: flagged, and every command only goes down.
  const auto iflags = col(log, "loop_flags");
  std::size_t first_stop = log.rows.size();
  for (std::size_t k = 0; k < log.rows.size(); ++k) {
    if ((static_cast<std::uint32_t>(log.rows[k][iflags]) & kLoopFlagStopping) != 0) {
      first_stop = k;
      break;
    }
  }
  ASSERT_LT(first_stop, log.rows.size());
  for (std::size_t k = first_stop + 1; k < log.rows.size(); ++k) {
    for (const char* u : {"u1_V", "u2_V", "u3_V"}) {
      ASSERT_LE(log.rows[k][col(log, u)], log.rows[k - 1][col(log, u)] + 1e-9) << "row " << k << " " << u;
    }
  }
  fs::remove_all(dir);
}

TEST(RunCommand, BadInputExitsWithTwo) {
  if (std::string(SOFTANKLE_CLI).empty()) GTEST_SKIP() << "command line not built";
  const fs::path dir = temp_dir("exit2");
  const std::string out = (dir / "out").string();
  const std::vector<std::vector<std::string>> cases = {
      {"run", (dir / "missing.yaml").string(), "--out", out},
      {"run", kShippedOpenLoop, "--out", out, "--duration", "-1"},
      {"run", kShippedOpenLoop, "--out", out, "--backend", "serial"},
      {"run", kShippedOpenLoop, "--out", out, "--controller", "pid", "--fast"},
      {"run", kShippedOpenLoop, "--out", out, "--rate", "5"},
      {"run", kShippedOpenLoop, "--out", out, "--cpu", "4095"},
  };
  for (const auto& args : cases) {
    Child c = spawn_cli(args, dir);
    EXPECT_EQ(wait_exit(c.pid), 2) << args.back() << ": " << slurp(c.out_file);
  }
  EXPECT_FALSE(fs::exists(dir / "out" / "log.csv"));
  fs::remove_all(dir);
}

// A session longer than the paper's 40-s experiments, under the supervisor, with subject 1 on the paper's sine. The
// paper's adaptive law only raises the switching gain, so ABS-SMC's valve commands step further each cycle as the
// session goes on (wind-up); the bounded law keeps them where they were. abs-smc-bounded runs the whole session
// without a fault (docs/controllers.md, "Long sessions").
TEST(Run, LongSessionsWindUpThePapersAdaptiveLawButNotTheBoundedOne) {
  const fs::path dir = temp_dir("long");
  const std::string scenario = write_file(dir / "long.yaml", R"(name: long-session
duration_s: 80
seed: 1
subject:
  id: 1
trajectory:
  kind: sine
  amplitude_deg: [10.0, 10.0]
  frequency_hz: 0.1
  approach_s: 2.0
)");
  // Largest per-cycle step of the controller's valve commands in [from, to) s of the log.
  auto largest_step = [](const CsvLog& log, double from, double to) {
    const std::size_t t = col(log, "t_s");
    const std::size_t u[3] = {col(log, "u1_ctrl_V"), col(log, "u2_ctrl_V"), col(log, "u3_ctrl_V")};
    double worst = 0.0;
    for (std::size_t k = 1; k < log.rows.size(); ++k) {
      if (log.rows[k][t] < from || log.rows[k][t] >= to) continue;
      for (std::size_t c : u) worst = std::max(worst, std::abs(log.rows[k][c] - log.rows[k - 1][c]));
    }
    return worst;
  };
  std::map<std::string, RunOutcome> out;
  std::map<std::string, std::pair<double, double>> steps;  // early (5-15 s), late (45-55 s)
  for (const std::string name : {"abs-smc", "abs-smc-bounded"}) {
    RunRequest req;
    req.scenario_path = scenario;
    req.out_dir = (dir / name).string();
    req.fast = true;
    req.controller = name;
    out[name] = run(req, config::default_controller_maker(), default_backends());
    const CsvLog log = read_log_csv(out[name].log_path);
    steps[name] = {largest_step(log, 5.0, 15.0), largest_step(log, 45.0, 55.0)};
  }
  EXPECT_GT(steps["abs-smc"].second, 1.8 * steps["abs-smc"].first) << "the paper's law winds up";
  EXPECT_LT(steps["abs-smc-bounded"].second, 1.3 * steps["abs-smc-bounded"].first) << "the bounded law does not";
  EXPECT_EQ(out["abs-smc-bounded"].reason, StopReason::kDuration) << out["abs-smc-bounded"].fault;
  EXPECT_EQ(out["abs-smc-bounded"].stats.cycles, 80300u) << "80 s and the 0.3-s stop ramp";
  EXPECT_LT(rad2deg(out["abs-smc-bounded"].stats.max_abs_error_rad), 3.0);
  fs::remove_all(dir);
}

}  // namespace
}  // namespace softankle::experiment

// Sessions from the command line, in real time: patient add/show and a fast session in JSON; a session killed midway
// (SIGKILL) is interrupted with its log readable; sessions and a ROM assessment against serve-sim over udp; and a
// running session driven by `session pause`, `resume`, `stop` and `estop`, which reach the process that runs it
// (found in the database by its lock).
#include <gtest/gtest.h>
#include <signal.h>
#include <cstdlib>
#include <csignal>
#include <cstdio>

#include <chrono>
#include <nlohmann/json.hpp>
#include <thread>

#include <filesystem>
#include <memory>

#include "softankle/session/session.hpp"
#include "support/shell.hpp"
#include "support/temp_dir.hpp"

namespace softankle::session {
namespace {

#ifdef SOFTANKLE_CLI
using test::run_shell;
using test::ShellResult;
const std::string kCli = SOFTANKLE_CLI;
namespace fs = std::filesystem;
// Real-time runs that the machine itself stalled (the supervisor stopping them, as it must) are tried this many times
// in all. Two were not enough once in a local CI run: both stalled in the AddressSanitizer pass (comm-watchdog, then
// a 5.7-ms period: loop-overrun), with nothing else running.
constexpr int kStallAttempts = 3;

// The data folder of a test.
struct Data {
  test::TempDir tmp{"softankle-session"};
  const fs::path& dir = tmp.path;
};

TEST(SessionCli, PatientAddShowAndAFastSessionSpeakJson) {
  Data d;
  const std::string data = " --data " + d.dir.string();
  auto r = run_shell(kCli + " patient add --code P7 --side left --mass-kg 70 --height-m 1.7 --json" + data);
  ASSERT_EQ(r.code, 0) << r.out;
  r = run_shell(kCli + " session run passive-rom --patient P7 --fast --json" + data);
  ASSERT_EQ(r.code, 0) << r.out;
  const auto s = nlohmann::json::parse(r.out);
  EXPECT_EQ(s["status"], "completed");
  EXPECT_GT(s["session_id"].get<int>(), 0);
  r = run_shell(kCli + " patient show P7 --json" + data);
  ASSERT_EQ(r.code, 0) << r.out;
  const auto p = nlohmann::json::parse(r.out);
  EXPECT_EQ(p["code"], "P7");
  EXPECT_EQ(p["side"], "left");
  EXPECT_EQ(p["rom_deg"]["dorsiflexion"], 20.0);
  ASSERT_EQ(p["sessions"].size(), 1u);
  EXPECT_EQ(p["sessions"][0]["status"], "completed");
  EXPECT_EQ(p["sessions"][0]["id"], s["session_id"]);
  // Bad input: exit 2, the option and the accepted range named.
  r = run_shell(kCli + " patient add --code P8 --side right --mass-kg 700 --height-m 1.7" + data + " 2>&1");
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.out.find("--mass-kg = 700"), std::string::npos) << r.out;
  r = run_shell(kCli + " session run passive-rom --patient P9 --fast" + data + " 2>&1");
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.out.find("no such patient"), std::string::npos) << r.out;
}

TEST(SessionCli, ASessionKilledMidwayIsInterruptedWithItsLogReadable) {
  // In real time: the loop runs for about 3 s, then the process is killed without any chance to record the outcome.
  // A session the supervisor stopped by itself before the kill (a machine that held the loop past the 50 ms stall
  // limit: CI once saw it) is tried once more, in a new folder, and said so.
  ShellResult r;
  std::unique_ptr<Data> d;
  std::string data;
  for (int attempt = 0; attempt < kStallAttempts; ++attempt) {
    d = std::make_unique<Data>();
    data = " --data " + d->dir.string();
    ASSERT_EQ(run_shell(kCli + " patient add --code K1 --side right --mass-kg 70 --height-m 1.7" + data).code, 0);
    r = run_shell("(" + kCli + " session run passive-rom --patient K1" + data +
                  " > /dev/null 2>&1 & pid=$!; sleep 3; kill -KILL $pid; wait $pid; echo rc=$?)");
    if (r.out.find("rc=137") != std::string::npos) break;
    const auto j = nlohmann::json::parse(run_shell(kCli + " patient show K1 --json" + data).out, nullptr, false);
    const bool stalled = !j.is_discarded() && j.contains("sessions") && j["sessions"].size() == 1 &&
                         j["sessions"][0].value("status", "") == "aborted";
    if (!stalled) break;
    std::fprintf(stderr, "the session ended before the kill (%s): once more\n", r.out.c_str());
  }
  EXPECT_NE(r.out.find("rc=137"), std::string::npos) << r.out;  // 128 + SIGKILL
  const auto show = run_shell(kCli + " patient show K1 --json" + data);
  ASSERT_EQ(show.code, 0) << show.out;
  const auto p = nlohmann::json::parse(show.out);
  ASSERT_EQ(p["sessions"].size(), 1u);
  EXPECT_EQ(p["sessions"][0]["status"], "interrupted");
  const std::string log = p["sessions"][0]["log"];
  const auto cols = read_log_columns(log, {"t_s", "phi_deg"});
  // About 3 s of a 1 kHz loop (less its start-up); the crash-safe writer loses at most 100 ms of it.
  EXPECT_GT(cols[0].size(), 1000u);
  EXPECT_GT(cols[0].back(), 1.0);
}
// `softankle serve-sim ARGS` on a free port, for the lifetime of this object: its endpoint ("" when it did not say
// one) from its output. The destructor ends it with SIGINT (serve-sim's Ctrl-C: it prints its counters and exits),
// then reads it to its end and closes it; --duration-s is only a bound in case the test dies, so that a slow machine
// (a client that takes seconds from its hello to its first cycle) never finds the box gone in the middle of a run.
struct ServeSim {
  FILE* pipe = nullptr;
  long pid = 0;
  std::string endpoint, first;
  explicit ServeSim(const std::string& args) {
    pipe = ::popen(("echo $$; exec " + kCli + " serve-sim --port 0 " + args).c_str(), "r");
    char line[4096];
    if (pipe == nullptr || std::fgets(line, sizeof line, pipe) == nullptr) return;
    pid = std::strtol(line, nullptr, 10);
    if (std::fgets(line, sizeof line, pipe) == nullptr) return;
    first = line;
    const auto at = first.find("udp://127.0.0.1:");
    if (at != std::string::npos) endpoint = first.substr(at, first.find_first_of(" ;\n", at) - at);
  }
  ~ServeSim() {
    if (pipe == nullptr) return;
    if (pid > 0) ::kill(static_cast<pid_t>(pid), SIGINT);
    char line[4096];
    while (std::fgets(line, sizeof line, pipe) != nullptr) {
    }
    ::pclose(pipe);
  }
};

// Runs `command BACKEND` against a fresh `serve-sim BOX_ARGS` and returns what it printed (the endpoint in *endpoint).
// A stall of the machine itself is the supervisor doing its job, not the link failing: a loop period over the 50 ms
// stall limit (a loaded 2-core CI machine once held the session's loop for 73 ms: loop-overrun), or the box's
// simulated robot held back while the loop's clock runs on, so that its pressures lag the loop's own valve model by
// more than 0.6 bar for 50 ms (pressure-tracking, once in CI at a direction change of the ROM assessment; a real
// robot's pressures are physics and are never held), or its samples stop (comm-watchdog). Such a run is tried again
// (at most kStallAttempts runs in all), with a new box, and said so. Any other end, or a stop on the last run, is
// what the test sees.
ShellResult run_against_box(const std::string& box_args, const std::string& command, std::string* endpoint) {
  ShellResult r;
  for (int attempt = 0; attempt < kStallAttempts; ++attempt) {
    {
      ServeSim box(box_args);
      if (box.endpoint.empty()) return {-1, "serve-sim gave no endpoint: " + box.first};
      *endpoint = box.endpoint;
      r = run_shell(command + " --backend " + box.endpoint);
    }
    const auto j = nlohmann::json::parse(r.out, nullptr, false);
    const std::string rule = j.is_discarded() ? "" : j.value("rule", "");
    if (r.code != 1 || !(rule == "loop-overrun" || rule == "pressure-tracking" || rule == "comm-watchdog")) break;
    std::fprintf(stderr, "the machine stalled the loop or the box (%s: %s): once more\n", rule.c_str(),
                 j.value("detail", "").c_str());
  }
  return r;
}

// The same session against `softankle serve-sim` over udp (in real time, both at a real-time priority where the
// machine grants it; the comm watchdog at its widest, 20 ms, so that a loaded CI machine does not stop it).
TEST(SessionCli, ASessionRunsAgainstServeSimOverUdp) {
  Data d;
  const std::string data = " --data " + d.dir.string();
  ASSERT_EQ(run_shell(kCli + " patient add --code U1 --side right --mass-kg 70 --height-m 1.7" + data).code, 0);
  const std::string protocol = (d.dir / "short.yaml").string();
  {
    std::FILE* f = std::fopen(protocol.c_str(), "w");
    ASSERT_NE(f, nullptr);
    std::fputs("name: short\nkind: passive-rom\napproach_s: 0.5\nmotion:\n  axis: inversion-eversion\n"
               "  waveform: sine\n  range_fraction: 0.5\n  peak_speed_deg_s: 10\n  repetitions: 1\n  hold_s: 0\n"
               "  warm_up:\n    repetitions: 0\n",
               f);
    std::fclose(f);
  }
  std::string endpoint;
  const ShellResult r = run_against_box(
      "--duration-s 300", kCli + " session run " + protocol + " --patient U1 --comm-timeout-ms 20 --json" + data,
      &endpoint);
  ASSERT_EQ(r.code, 0) << r.out;
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["status"], "completed") << r.out;
  EXPECT_EQ(j["backend"], endpoint);
  EXPECT_FALSE(j.contains("simulated_subject"));  // the patient is on the box's side
  // It went where the plan asked: 50 % of the 25 deg inversion limit (the robot's reach; 80 % of the default ROM is
  // 28) and of the 12 deg eversion limit (80 % of 15), within 1.5 deg.
  EXPECT_NEAR(j["metrics"]["reached_deg"]["inversion"].get<double>(), 12.5, 1.5);
  EXPECT_NEAR(j["metrics"]["reached_deg"]["eversion"].get<double>(), 6.0, 1.5);
  EXPECT_EQ(j["metrics"]["log_complete"], true);
}

// A ROM assessment against `serve-sim` with the paper's subject 1 on the box's side: the F/T torque comes over the
// link, and every direction ends at the threshold, inside the limits.
TEST(SessionCli, ARomAssessmentRunsAgainstServeSimOverUdp) {
  Data d;
  const std::string data = " --data " + d.dir.string();
  ASSERT_EQ(run_shell(kCli + " patient add --code U2 --side right --mass-kg 70 --height-m 1.7" + data).code, 0);
  std::string endpoint;
  const ShellResult r =
      run_against_box("--duration-s 300 --scenario " + std::string(SOFTANKLE_SOURCE_DIR) + "/scenarios/sine-subject-1.yaml",
                      kCli + " assess rom --patient U2 --speed-deg-s 10 --comm-timeout-ms 20 --json" + data, &endpoint);
  ASSERT_EQ(r.code, 0) << r.out;
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["status"], "completed") << r.out;
  EXPECT_FALSE(j.contains("truth_rom_deg"));  // the patient is on the box's side: no model to compare with
  for (const char* dir : {"dorsiflexion", "plantarflexion", "inversion", "eversion"}) {
    EXPECT_EQ(j["ended_by"][dir], "threshold") << dir;
    EXPECT_GE(j["torque_nm"][dir].get<double>(), 2.0) << dir;
    EXPECT_GT(j["rom_deg"][dir].get<double>(), 1.0) << dir;
    EXPECT_LT(j["rom_deg"][dir].get<double>(), j["limits_deg"][dir].get<double>()) << dir;
  }
}

// Waits until `session <what>` finds a running session (or gives up after 20 s); returns its exit code.
int control(const std::string& what, const std::string& data) {
  for (int k = 0; k < 200; ++k) {
    const auto r = run_shell(kCli + " session " + what + " --json" + data + " 2>/dev/null");
    if (r.code == 0) return 0;
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  return 2;
}

nlohmann::json only_session(const std::string& code, const std::string& data) {
  const auto show = run_shell(kCli + " patient show " + code + " --json" + data);
  EXPECT_EQ(show.code, 0) << show.out;
  const auto p = nlohmann::json::parse(show.out);
  EXPECT_EQ(p["sessions"].size(), 1u);
  return p["sessions"][0];
}

TEST(SessionControl, EstopFromTheCommandLineAbortsTheRunningSessionWithTheEstopRule) {
  test::TempDir d("softankle-control");
  const std::string data = " --data " + d.str();
  ASSERT_EQ(run_shell(kCli + " patient add --code E1 --side right --mass-kg 70 --height-m 1.7" + data).code, 0);
  // No session runs: the command says so (exit 2).
  EXPECT_EQ(run_shell(kCli + " session estop" + data + " 2>/dev/null").code, 2);
  std::thread session([&] {
    const auto r = run_shell(kCli + " session run passive-rom --patient E1 --json" + data);
    EXPECT_EQ(r.code, 1) << r.out;  // 1: the supervisor stopped it
  });
  std::this_thread::sleep_for(std::chrono::milliseconds(1500));
  EXPECT_EQ(control("estop", data), 0);
  session.join();
  const auto s = only_session("E1", data);
  EXPECT_EQ(s["status"], "aborted");
  EXPECT_EQ(s["rule"], "estop");
}

TEST(SessionControl, PauseResumeAndStopFromTheCommandLine) {
  test::TempDir d("softankle-control");
  const std::string data = " --data " + d.str();
  ASSERT_EQ(run_shell(kCli + " patient add --code C1 --side right --mass-kg 70 --height-m 1.7" + data).code, 0);
  std::thread session([&] {
    const auto r = run_shell(kCli + " session run passive-rom --patient C1 --json" + data);
    EXPECT_EQ(r.code, 0) << r.out;
  });
  std::this_thread::sleep_for(std::chrono::milliseconds(1500));
  EXPECT_EQ(control("pause", data), 0);
  std::this_thread::sleep_for(std::chrono::milliseconds(2000));
  EXPECT_EQ(control("resume", data), 0);
  std::this_thread::sleep_for(std::chrono::milliseconds(1000));
  EXPECT_EQ(control("stop", data), 0);
  session.join();
  const auto s = only_session("C1", data);
  EXPECT_EQ(s["status"], "stopped");
  // The log shows the pause (loop flag 9: paused or slowing) for about the 2 s between pause and resume, and the
  // path's time standing still meanwhile.
  const auto cols = read_log_columns(s["log"].get<std::string>(), {"t_s", "loop_flags"});
  double paused_s = 0.0;
  for (std::size_t k = 1; k < cols[0].size(); ++k) {
    if ((static_cast<std::uint32_t>(cols[1][k]) & (1u << 9)) != 0) paused_s += cols[0][k] - cols[0][k - 1];
  }
  EXPECT_GT(paused_s, 1.5);
  EXPECT_LT(paused_s, 3.5);
}
#endif

}  // namespace
}  // namespace softankle::session

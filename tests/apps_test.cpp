// The command line as a user runs it: exit codes, JSON keys, clear errors.
#include <gtest/gtest.h>

#include <array>
#include <cstdio>
#include <nlohmann/json.hpp>
#include <string>
#include <sys/wait.h>
#include <unistd.h>

#include <filesystem>
#include "support/shell.hpp"

namespace {
using Result = softankle::test::ShellResult;
/// Runs the command line; `merge_stderr` puts stderr into the output (for messages), else it is dropped (for JSON).
Result run_cli(const std::string& args, bool merge_stderr) {
  return softankle::test::run_shell(std::string(SOFTANKLE_CLI) + " " + args +
                                    (merge_stderr ? " 2>&1" : " 2>/dev/null"));
}
Result run(const std::string& args) { return run_cli(args, true); }
Result run_stdout(const std::string& args) { return run_cli(args, false); }
}  // namespace

TEST(Cli, IkJsonHasTheDocumentedKeys) {
  const Result r = run_stdout("ik --theta-deg 0 --phi-deg 10 --json");
  ASSERT_EQ(r.code, 0) << r.out;
  const auto j = nlohmann::json::parse(r.out);
  ASSERT_EQ(j["wire_length_m"].size(), 3u);
  ASSERT_EQ(j["actuator_mm"].size(), 3u);
  ASSERT_EQ(j["contraction_pct"].size(), 3u);
  ASSERT_EQ(j["jacobian_m_per_rad"].size(), 3u);
  ASSERT_EQ(j["jacobian_m_per_rad"][0].size(), 2u);
  EXPECT_NEAR(j["actuator_mm"][0].get<double>(), 12.2, 0.05);  // muscle 1 contracts for plantarflexion
  EXPECT_NEAR(j["actuator_mm"][1].get<double>(), -8.6, 0.05);
}

TEST(Cli, FkInvertsIk) {
  const auto ik = nlohmann::json::parse(run_stdout("ik --theta-deg 7 --phi-deg -4 --json").out);
  const std::string a = std::to_string(ik["actuator_mm"][0].get<double>()) + " " +
                        std::to_string(ik["actuator_mm"][1].get<double>()) + " " +
                        std::to_string(ik["actuator_mm"][2].get<double>());
  const Result r = run_stdout("fk --actuator-mm " + a + " --json");
  ASSERT_EQ(r.code, 0);
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_NEAR(j["theta_deg"].get<double>(), 7.0, 1e-3);
  EXPECT_NEAR(j["phi_deg"].get<double>(), -4.0, 1e-3);
  EXPECT_LT(j["residual_m"].get<double>(), 1e-8);
  EXPECT_GE(j["iterations"].get<int>(), 1);
}

TEST(Cli, UnreachableFkIsAClearErrorWithExitTwo) {
  const Result r = run("fk --actuator-mm 50 50 50");
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.out.find("not reachable"), std::string::npos) << r.out;
}

TEST(Cli, BadArgumentsExitTwo) {
  EXPECT_EQ(run("ik --theta-deg 0").code, 2);                 // missing --phi-deg
  EXPECT_EQ(run("ik --theta-deg abc --phi-deg 0").code, 2);   // not a number
  EXPECT_EQ(run("ik --theta-deg 99 --phi-deg 0").code, 2);    // out of range
  EXPECT_EQ(run("nonsense").code, 2);
  EXPECT_EQ(run("workspace --step-deg 0").code, 2);
  EXPECT_EQ(run("simulate /nonexistent.yaml --out /tmp/x").code, 2);
}

TEST(Cli, BadRobotFileIsExitTwoWithKeyAndRange) {
  const std::string path = ::testing::TempDir() + "bad-robot.yaml";
  std::FILE* f = std::fopen(path.c_str(), "w");
  std::fputs("geometry: 3\n", f);
  std::fclose(f);
  const Result r = run("ik --theta-deg 0 --phi-deg 0 --robot " + path);
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.out.find(path), std::string::npos) << r.out;
}

TEST(Cli, WorkspaceJsonSaysTheRehabilitationRangeIsFeasible) {
  const Result r = run_stdout("workspace --range-deg 25 --step-deg 5 --json");
  ASSERT_EQ(r.code, 0);
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["points"].get<int>(), 121);
  EXPECT_EQ(j["feasible_points"].get<int>(), 121);
  EXPECT_GT(j["min_margin"].get<double>(), 0.0);
}

TEST(Cli, SimulateOpenLoopWritesLogAndSummary) {
  const std::string out = ::testing::TempDir() + "sim-open";
  const Result r = run_stdout(std::string("simulate ") + SOFTANKLE_SOURCE_DIR + "/scenarios/open-loop-steps.yaml --out " +
                              out + " --overwrite --json");
  ASSERT_EQ(r.code, 0) << r.out;
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["controller"], "open-loop");
  EXPECT_EQ(j["cycles"].get<int>(), 12300) << "12 s, then the protective stop";
  EXPECT_TRUE(j["completed"].get<bool>());
  EXPECT_EQ(j["supervisor"]["state"], "ok") << "the shipped steps stay within the supervisor's limits";
  std::FILE* f = std::fopen((out + "/log.csv").c_str(), "r");
  ASSERT_NE(f, nullptr);
  std::fclose(f);
}

TEST(Cli, GainsCheckPassesTheShippedFileAndFailsABadOne) {
  const Result ok = run_stdout(std::string("gains-check ") + SOFTANKLE_SOURCE_DIR + "/config/controllers/bs-smc.yaml --json");
  ASSERT_EQ(ok.code, 0) << ok.out;
  const auto j = nlohmann::json::parse(ok.out);
  EXPECT_TRUE(j["all_hold"].get<bool>());
  EXPECT_GE(j["conditions"].size(), 10u);
  // h = 0.02 breaks det B = h (c1 + k1) - 1/4 > 0 (paper eq. 47): exit 1, and the condition is named.
  std::FILE* in = std::fopen((std::string(SOFTANKLE_SOURCE_DIR) + "/config/controllers/bs-smc.yaml").c_str(), "r");
  std::string text;
  for (int c = std::fgetc(in); c != EOF; c = std::fgetc(in)) text += static_cast<char>(c);
  std::fclose(in);
  const auto pos = text.find("  h: [120.0, 120.0]");
  ASSERT_NE(pos, std::string::npos);
  text.replace(pos, 19, "  h: [0.02, 120.0]");
  const std::string path = ::testing::TempDir() + "bad-gains.yaml";
  std::FILE* out = std::fopen(path.c_str(), "w");
  std::fputs(text.c_str(), out);
  std::fclose(out);
  const Result bad = run("gains-check " + path);
  EXPECT_EQ(bad.code, 1) << bad.out;
  EXPECT_NE(bad.out.find("FAIL"), std::string::npos) << bad.out;
  EXPECT_NE(bad.out.find("det B"), std::string::npos) << bad.out;
}

TEST(Cli, SimulateClosedLoopReportsMetricsAndTheAdaptiveLaw) {
  const std::string out = ::testing::TempDir() + "sim-closed";
  const Result r = run_stdout(std::string("simulate ") + SOFTANKLE_SOURCE_DIR +
                              "/scenarios/sine-no-subject.yaml --controller abs-smc --out " + out + " --overwrite --json");
  ASSERT_EQ(r.code, 0) << r.out;
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["controller"], "abs-smc");
  EXPECT_EQ(j["adaptive_law"], "paper");
  ASSERT_EQ(j["metrics"]["actuator_me_mm"].size(), 3u);
  ASSERT_EQ(j["metrics"]["angle_rmsd_deg"].size(), 2u);
  // it tracks: within a few degrees of a +-10 deg sine on the default simulated robot
  EXPECT_LT(j["metrics"]["angle_me_deg"][0].get<double>(), 5.0);
  EXPECT_LT(j["metrics"]["angle_me_deg"][1].get<double>(), 5.0);
  // a closed-loop scenario without a controller is a clear error
  EXPECT_EQ(run(std::string("simulate ") + SOFTANKLE_SOURCE_DIR + "/scenarios/sine-no-subject.yaml --out " + out +
                " --overwrite").code,
            2);
}

// A desired path that crosses a supervisor limit: simulate and run both report the rule and exit with 1 (0 ran to
// the end, 1 stopped by the supervisor, 2 bad input).
TEST(Cli, ASupervisorStopIsExitOneInSimulateAsInRun) {
  const std::string dir = ::testing::TempDir() + "supervisor-stop-" + std::to_string(::getpid());
  std::filesystem::create_directories(dir);
  const std::string scenario = dir + "/beyond.yaml";
  std::FILE* f = std::fopen(scenario.c_str(), "w");
  std::fputs("name: beyond-limit\nduration_s: 6\ntrajectory:\n  kind: step\n  from_deg: [0, 0]\n"
             "  to_deg: [33, 0]\n  step_time_s: 3.0\n",
             f);
  std::fclose(f);
  const Result s = run_stdout("simulate " + scenario + " --controller abs-smc --out " + dir + "/sim --json");
  EXPECT_EQ(s.code, 1) << s.out;
  const auto j = nlohmann::json::parse(s.out);
  EXPECT_EQ(j["supervisor"]["rule"], "reference-limit");
  EXPECT_EQ(j["supervisor"]["t_s"].get<double>(), 3.0);
  EXPECT_FALSE(j["completed"].get<bool>());
  const Result text = run("simulate " + scenario + " --controller abs-smc --out " + dir + "/sim --overwrite");
  EXPECT_EQ(text.code, 1);
  EXPECT_NE(text.out.find("supervisor: STOPPED the run at t = 3.000 s: reference-limit"), std::string::npos)
      << text.out;
  const Result r = run("run " + scenario + " --controller abs-smc --fast --quiet --out " + dir + "/run");
  EXPECT_EQ(r.code, 1) << r.out;
  EXPECT_NE(r.out.find("reference-limit"), std::string::npos) << r.out;
  std::filesystem::remove_all(dir);
}

// The comma lists of reproduce and sweep are CLI11's (->delimiter(',') with IsMember): a bad item is exit 2 and named
// with what is accepted, before anything runs or is written.
TEST(Cli, BadCommaListItemsExitTwoAndNameWhatIsAccepted) {
  const std::string out = ::testing::TempDir() + "never-written";
  const Result c = run("reproduce --out " + out + " --controllers bs-smc,nope");
  EXPECT_EQ(c.code, 2);
  EXPECT_NE(c.out.find("error: --controllers: nope not in {bs-smc,abs-smc,"), std::string::npos) << c.out;
  const Result s = run("reproduce --out " + out + " --subjects 1,7");
  EXPECT_EQ(s.code, 2);
  EXPECT_NE(s.out.find("--subjects: 7 not in {1,2,3,4,5,none}"), std::string::npos) << s.out;
  const Result n = run("reproduce --out " + out + " --subjects none,2");
  EXPECT_EQ(n.code, 2);
  EXPECT_NE(n.out.find("none stands alone"), std::string::npos) << n.out;
  const Result e = run("reproduce --out " + out + " --experiments step,stp");
  EXPECT_EQ(e.code, 2);
  EXPECT_NE(e.out.find("--experiments: stp not in {step,sine-no-subject,sine-subject,disturbance}"),
            std::string::npos) << e.out;
  const Result empty = run("reproduce --out " + out + " --controllers ''");
  EXPECT_EQ(empty.code, 2);
  EXPECT_NE(empty.out.find("error: --controllers: an empty item; give a comma-separated list"), std::string::npos)
      << empty.out;
  const Result w = run("sweep --out " + out + " --controllers pid,nope");
  EXPECT_EQ(w.code, 2);
  EXPECT_NE(w.out.find("--controllers: nope not in"), std::string::npos) << w.out;
  EXPECT_FALSE(std::filesystem::exists(out));
  const Result o = run(std::string("simulate ") + SOFTANKLE_SOURCE_DIR + "/scenarios/step.yaml");
  EXPECT_EQ(o.code, 2);
  EXPECT_NE(o.out.find("--out is required"), std::string::npos) << o.out;
}

// `softankle study run` (docs/studies.md): a study's table and its outcome, a rerun that runs nothing, exit 1 when a
// task failed, exit 2 and a message for a bad file.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>

#include "support/shell.hpp"
#include "support/temp_dir.hpp"

namespace softankle::test {
namespace {

const std::string kCli = SOFTANKLE_CLI;

// The shipped grid's first 4 of its 32 tasks (all 32 take 40 s under AddressSanitizer; the whole engine is in
// study_test.cpp).
TEST(StudyCommand, RunsTheShippedGridThenNothingOnARerun) {
  TempDir d;
  const std::string cmd = kCli + " study run " + std::string(SOFTANKLE_SOURCE_DIR) + "/studies/gains-grid.yaml --out " +
                          d.str() + " --range 0:4 --json --quiet";
  const ShellResult first = run_shell(cmd);
  ASSERT_EQ(first.code, 0) << first.out;
  const auto j = nlohmann::json::parse(first.out);
  EXPECT_EQ(j["tasks"], 32);
  EXPECT_EQ(j["ran"], 4);
  EXPECT_EQ(j["failed"], 0);
  std::ifstream csv(d.path / "results.csv");
  std::string header, line;
  std::getline(csv, header);
  int rows = 0;
  while (std::getline(csv, line)) ++rows;
  EXPECT_EQ(rows, 4);
  EXPECT_EQ(header.rfind("task,scenario,controller,seed,controller.gains.k1,controller.gains.h,status,error,", 0), 0u)
      << header;
  const ShellResult again = run_shell(cmd);
  ASSERT_EQ(again.code, 0) << again.out;
  EXPECT_EQ(nlohmann::json::parse(again.out)["ran"], 0);
  EXPECT_EQ(nlohmann::json::parse(again.out)["skipped"], 4);
  const ShellResult bad = run_shell(kCli + " study run " + std::string(SOFTANKLE_SOURCE_DIR) +
                                    "/studies/gains-grid.yaml --out " + d.str() + " --range 5:40 --quiet 2>&1");
  EXPECT_EQ(bad.code, 2) << bad.out;
  EXPECT_NE(bad.out.find("FIRST < LAST <= 32"), std::string::npos) << bad.out;
}

TEST(StudyCommand, AFailedTaskExitsOneABadFileTwo) {
  TempDir d;
  std::ofstream(d.path / "f.yaml") << "name: f\nscenarios: [step]\ncontrollers: [bs-smc]\ngrid:\n"
                                      "  - key: truth.mass_scale\n    values: [-1]\n  - key: scenario.duration_s\n"
                                      "    values: [11]\nseeds: [1]\n";
  const ShellResult failed = run_shell(kCli + " study run " + (d.path / "f.yaml").string() + " --out " + d.str() +
                                       "/out --quiet 2>&1");
  EXPECT_EQ(failed.code, 1) << failed.out;
  EXPECT_NE(failed.out.find("1 failed"), std::string::npos) << failed.out;
  std::ofstream(d.path / "bad.yaml") << "name: bad\nscenarios: [step]\ncontrollers: [lqr]\nseeds: [1]\n";
  const ShellResult bad = run_shell(kCli + " study run " + (d.path / "bad.yaml").string() + " --out " + d.str() +
                                    "/bad --quiet 2>&1");
  EXPECT_EQ(bad.code, 2) << bad.out;
  EXPECT_NE(bad.out.find("controllers[0] = lqr"), std::string::npos) << bad.out;
  EXPECT_FALSE(std::filesystem::exists(d.path / "bad"));
}

// `calibrate --ranges FILE` reads the uncertain parameters from FILE: a bad one exits 2 naming its problems, before
// any robot runs or any file is written.
TEST(CalibrateCommand, ABadRangesFileExitsTwoNamingItsProblems) {
  TempDir d;
  std::ofstream(d.path / "ranges.yaml") << "parameters:\n  - {key: truth.mass_scale, from: 1.3, to: 1.0, source: x}\n"
                                           "  - {key: robot.effects.pulley_mu, from: 0.1, to: 0.2, scale: log}\n";
  const ShellResult bad = run_shell(kCli + " calibrate --ranges " + (d.path / "ranges.yaml").string() + " --out " +
                                    d.str() + "/cal --quiet 2>&1");
  EXPECT_EQ(bad.code, 2) << bad.out;
  EXPECT_NE(bad.out.find("parameters[0].to"), std::string::npos) << bad.out;
  EXPECT_NE(bad.out.find("parameters[1].source"), std::string::npos) << bad.out;
  EXPECT_FALSE(std::filesystem::exists(d.path / "cal"));
}

// reproduce --uncertainty's Slurm and part options: --slurm and --part only with --uncertainty, --part as I/C with
// I < C; each exits 2 naming the option, before anything is written.
TEST(CalibrateCommand, TheReproductionOverTheSamplesSlurmAndPartOptionsAreChecked) {
  TempDir d;
  const std::string out = d.str() + "/rep";
  const std::pair<std::string, std::string> cases[] = {
      {"--slurm --tasks-per-job 4", "--slurm"},
      {"--part 0/2", "--part"},
      {"--uncertainty --part 2/2", "--part"},
      {"--uncertainty --part 1-2", "--part"},
      {"--uncertainty --slurm --part 0/2", "--part"},
      {"--uncertainty --slurm --tasks-per-job 0", "--tasks-per-job"},
  };
  for (const auto& [args, key] : cases) {
    const ShellResult r = run_shell(kCli + " reproduce --out " + out + " --quiet " + args + " 2>&1");
    EXPECT_EQ(r.code, 2) << args << ": " << r.out;
    EXPECT_NE(r.out.find(key), std::string::npos) << args << ": " << r.out;
    EXPECT_FALSE(std::filesystem::exists(out)) << args;
  }
}

// `study report DIR` after the shipped grid's first tasks, and `robustness` end to end on a small preset: its page,
// its JSON (one controller, its cases), its figures.
TEST(StudyCommand, ReportAndRobustnessRunEndToEnd) {
  TempDir d;
  const ShellResult run = run_shell(kCli + " study run " + std::string(SOFTANKLE_SOURCE_DIR) +
                                    "/studies/gains-grid.yaml --out " + d.str() + "/grid --range 0:4 --quiet");
  ASSERT_EQ(run.code, 0) << run.out;
  const ShellResult rep = run_shell(kCli + " study report " + d.str() + "/grid --json");
  ASSERT_EQ(rep.code, 0) << rep.out;
  const auto j = nlohmann::json::parse(rep.out);
  EXPECT_EQ(j["rows"], 4);
  EXPECT_EQ(j["figures"].size(), 14u);  // 7 metric columns x 2 parameters
  EXPECT_TRUE(std::filesystem::is_regular_file(d.path / "grid" / "report" / "report.md"));
  const ShellResult none = run_shell(kCli + " study report " + d.str() + "/nothing 2>&1");
  EXPECT_EQ(none.code, 2) << none.out;

  std::ofstream(d.path / "r.yaml") << "name: r\nscenarios: [sine-no-subject, sine-subject-3]\ncontrollers: [bs-smc]\n"
                                      "grid:\n  - key: scenario.duration_s\n    values: [8]\n"
                                      "sample:\n  method: sobol\n  count: 2\n  parameters:\n"
                                      "    - {key: truth.muscle_force_scale, from: 0.8, to: 1.0}\nseeds: [1]\n";
  const ShellResult rob = run_shell(kCli + " robustness --study " + (d.path / "r.yaml").string() + " --out " +
                                    d.str() + "/rob --quiet --json");
  ASSERT_EQ(rob.code, 0) << rob.out;
  const auto r = nlohmann::json::parse(rob.out);
  EXPECT_EQ(r["tasks"], 4);
  EXPECT_EQ(r["controllers"]["bs-smc"]["cases"], 2);
  EXPECT_EQ(r["controllers"]["bs-smc"]["runs"], 4);
  EXPECT_TRUE(r["controllers"]["bs-smc"]["figures"]["with_subject_me_pct"]["median"].is_number());
  EXPECT_TRUE(std::filesystem::is_regular_file(d.path / "rob" / "robustness.md"));
  EXPECT_TRUE(std::filesystem::is_regular_file(d.path / "rob" / "figures" / "robustness.png"));
  EXPECT_TRUE(std::filesystem::is_regular_file(d.path / "rob" / "report" / "report.md"));
}

}  // namespace
}  // namespace softankle::test

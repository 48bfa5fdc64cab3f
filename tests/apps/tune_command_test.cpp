// `softankle tune` (docs/tuning.md): a tiny tune through the command line writes a controller file that
// `gains-check` accepts and `simulate --controller-config` runs; bad input is exit 2 with the problem named.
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

TEST(TuneCommand, WritesAControllerFileThatGainsCheckAndSimulateAccept) {
  TempDir d;
  const auto study = d.path / "tiny.yaml";
  std::ofstream(study) << "name: tiny\nscenarios: [sine-no-subject]\ncontrollers: [bs-smc]\n"
                          "grid:\n  - key: scenario.duration_s\n    values: [5]\nseeds: [1]\n";
  const std::string out = (d.path / "out").string();
  const ShellResult r = run_shell(kCli + " tune bs-smc --study " + study.string() +
                                  " --objective angle_rmsd_deg --evaluations 4 --held-out-seeds 101:102 --jobs 1 "
                                  "--json --quiet --out " + out);
  ASSERT_EQ(r.code, 0) << r.out;
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["controller"], "bs-smc");
  EXPECT_EQ(j["optimiser"]["evaluations"], 4);
  EXPECT_LE(j["training"]["tuned"]["objective"].get<double>(), j["training"]["calibrated"]["objective"].get<double>());
  EXPECT_EQ(j["held_out"]["tuned"]["tasks"], 1);
  const ShellResult check = run_shell(kCli + " gains-check " + out + "/gains.yaml");
  EXPECT_EQ(check.code, 0) << check.out;
  const ShellResult sim = run_shell(kCli + " simulate " + std::string(SOFTANKLE_SOURCE_DIR) +
                                    "/scenarios/sine-no-subject.yaml --set scenario.duration_s=5 --controller bs-smc "
                                    "--controller-config " + out + "/gains.yaml --quiet --out " + (d.path / "sim").string());
  EXPECT_EQ(sim.code, 0) << sim.out;
  // the folder holds a tune now: refused without --overwrite
  const ShellResult again = run_shell(kCli + " tune bs-smc --study " + study.string() +
                                      " --objective angle_rmsd_deg --evaluations 1 --held-out-seeds none --quiet "
                                      "--out " + out + " 2>&1");
  EXPECT_EQ(again.code, 2) << again.out;
}

TEST(TuneCommand, BadInputIsExitTwoWithTheProblemNamed) {
  const std::string study = std::string(SOFTANKLE_SOURCE_DIR) + "/studies/tune-bs-smc.yaml";
  const ShellResult r = run_shell(kCli + " tune lqr --study " + study +
                                  " --objective angle_rmsd_deg --statistic median --held-out-seeds 1:2 2>&1");
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.out.find("CONTROLLER = lqr: expected bs-smc, abs-smc or abs-smc-bounded"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("--statistic = median: expected mean, max or p90"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("--held-out-seeds = 1:2: expected seeds that are not the study's training seeds (1)"),
            std::string::npos)
      << r.out;
  const ShellResult b = run_shell(kCli + " tune bs-smc --study " + study + " --objective angle_rmsd_deg --bound h20 2>&1");
  EXPECT_EQ(b.code, 2);
  EXPECT_NE(b.out.find("--bound = h20: expected NAME=LO:HI"), std::string::npos) << b.out;
}

}  // namespace
}  // namespace softankle::test

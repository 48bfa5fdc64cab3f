// `softankle identify` (docs/identification.md): the predictor is the plant's valve to the log's rounding; fitted to
// the simulated robot's protocol logs, the truth is inside the 95 % interval of >= 90 % of the identifiable
// parameters over 10 seeds, with validation fit >= 90 %; what the logs do not excite, or cannot tell apart, is
// flagged; the written robot file loads as fitted; the result is the same with one thread and with two; bad input
// is named.
#include "softankle/experiment/identify.hpp"

#include <fmt/format.h>
#include <gtest/gtest.h>
#include <sys/stat.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>

#include "softankle/config/loader.hpp"
#include "softankle/core/error.hpp"
#include "softankle/experiment/simulate.hpp"
#include "support/files.hpp"
#include "support/identify_logs.hpp"
#include "support/problems.hpp"
#include "support/shell.hpp"
#include "support/temp_dir.hpp"

namespace softankle::experiment {
namespace {

namespace fs = std::filesystem;
using test::TempDir;
using test::param;
using test::protocol_log;

// The plant's valves as summary.json records them, with the robot file's supply and integrator.
ValveModel true_model(const std::string& log) {
  std::ifstream in(fs::path(log).parent_path() / "summary.json");
  const auto j = nlohmann::json::parse(in);
  const auto& v = j["truth"]["valve"];
  const model::RobotParams robot = config::load_robot(j["robot_file"].get<std::string>());
  ValveModel m;
  m.valve = robot.valve;
  for (std::size_t b = 0; b < 6; ++b) {
    m.valve.time_constant_s[b] = v["time_constant_s"][b].get<double>();
    m.valve.dead_time_s[b] = v["dead_time_s"][b].get<double>();
  }
  m.valve.time_constant_scale = 1.0;
  m.valve.pressure_at_max_pa = v["pressure_at_max_bar"].get<double>() * 1e5;
  m.valve.linearity_fs = v["linearity_fs"].get<double>();
  m.valve.hysteresis_fs = v["hysteresis_fs"].get<double>();
  for (int i = 0; i < 3; ++i) m.repeat_offset_fs[i] = v["repeat_offset_fs"][static_cast<std::size_t>(i)].get<double>();
  m.supply_pa = robot.valve.supply_pressure_pa;
  m.substeps = robot.integrator.substeps;
  return m;
}

TEST(Identify, ThePredictorIsThePlantsValveToTheLogsRounding) {
  TempDir d("softankle-identify");
  for (const char* name : {"valve-steps", "chirp"}) {
    const std::string path = protocol_log(d, name, 2);
    const ValveLog log = read_valve_log(path);
    ASSERT_FALSE(log.true_pressure_bar[0].empty());
    const auto pred = predict_valve_pressures(log, true_model(path));
    // From 1 s on (the states start from the first 20 ms of noisy measurements; that decays with the time
    // constant): the log's 5 decimals.
    double worst = 0.0;
    for (std::size_t i = 0; i < 3; ++i) {
      for (std::size_t k = 1000; k < log.size(); ++k) worst = std::max(worst, std::abs(pred[i][k] - log.true_pressure_bar[i][k]));
    }
    EXPECT_LT(worst, 1.5e-5) << name;
    // And a wrong model is visibly wrong: 10 % slower valves miss by far more.
    ValveModel slow = true_model(path);
    slow.valve.time_constant_scale = 1.1;
    const auto off = predict_valve_pressures(log, slow);
    double miss = 0.0;
    for (std::size_t k = 1000; k < log.size(); ++k) miss = std::max(miss, std::abs(off[0][k] - log.true_pressure_bar[0][k]));
    EXPECT_GT(miss, 100.0 * worst) << name;
  }
}

// The issue's acceptance: 10 seeds (10 robots: each its own regulator offsets, noise and muscle spread), the steps
// and the PRBS fitted (their last 30 % held out), one thread.
TEST(Identify, RecoversTheSimulatedRobotsValvesOverTenSeeds) {
  TempDir d("softankle-identify");
  int inside = 0, counted = 0;
  for (std::uint64_t seed = 1; seed <= 10; ++seed) {
    IdentifyRequest req;
    req.logs = {protocol_log(d, "valve-steps", seed), protocol_log(d, "valve-prbs", seed)};
    req.threads = 1;
    const IdentifyResult r = identify(req);
    ASSERT_TRUE(r.has_truth);
    EXPECT_GE(r.min_fit_pct, 90.0) << "seed " << seed;
    EXPECT_EQ(r.validation.size(), 6u);
    // The residuals are the sensors' noise (0.005 bar) on every seed: the regulators' hysteresis is a play, so no
    // plateau drifts (seed 2's valve 2 at 1.5 bar did, by 0.0062 bar, while the direction came from the pressure after
    // its errors).
    EXPECT_GT(r.residual_sigma, 0.0048) << "seed " << seed;
    EXPECT_LT(r.residual_sigma, 0.0052) << "seed " << seed;
    for (const auto& p : r.parameters) {
      if (!p.identifiable) continue;
      ASSERT_TRUE(p.truth.has_value()) << p.name;
      ++counted;
      if (*p.truth >= p.ci_lo && *p.truth <= p.ci_hi) {
        ++inside;
      } else {
        std::printf("seed %d: %s = %.6g [%.6g, %.6g], truth %.6g\n", static_cast<int>(seed), p.name.c_str(), p.value,
                    p.ci_lo, p.ci_hi, *p.truth);
      }
    }
    // The 6-bar knots are never reached: held, not identifiable, and said so.
    for (const char* name : {"valve.time_constant_s[5]", "valve.dead_time_s[5]"}) {
      EXPECT_FALSE(param(r, name).identifiable) << name;
      EXPECT_FALSE(param(r, name).note.empty()) << name;
      EXPECT_EQ(param(r, name).value, param(r, name).start) << name;  // robot.yaml keeps the robot file's
    }
    // The valves' own 25 % slower time constants are found (the fit starts from the nominal ones).
    EXPECT_NEAR(param(r, "valve.time_constant_s[2]").value, 0.075, 0.002) << "seed " << seed;
  }
  ASSERT_GE(counted, 9 * 16 + 10);  // 16 of the 18 identifiable on each seed, at least 10 on seed 2
  std::printf("truth inside the 95 %% interval: %d of %d\n", inside, counted);
  EXPECT_GE(inside, static_cast<int>(std::ceil(0.9 * counted)));
}

TEST(Identify, WhatTheLogsDoNotExciteIsFlaggedAndLeftAtTheRobotFilesValue) {
  TempDir d("softankle-identify");
  // The PRBS alone: +-0.2 bar about 3 and 3.66 bar. The knots at 1, 5 and 6 bar are (nearly) not excited: each is
  // flagged with why, and left at the robot file's value.
  IdentifyRequest req;
  req.logs = {protocol_log(d, "valve-prbs", 4)};
  req.threads = 1;
  const IdentifyResult one = identify(req);
  for (const char* name : {"valve.time_constant_s[0]", "valve.time_constant_s[4]", "valve.time_constant_s[5]",
                           "valve.dead_time_s[4]", "valve.dead_time_s[5]"}) {
    EXPECT_FALSE(param(one, name).identifiable) << name;
    EXPECT_FALSE(param(one, name).note.empty()) << name;
    EXPECT_EQ(param(one, name).value, param(one, name).start) << name;
  }
  EXPECT_GE(one.warnings.size(), 5u);
  // The knots at 3 bar, which it does excite, are found.
  EXPECT_TRUE(param(one, "valve.time_constant_s[2]").identifiable);
  EXPECT_TRUE(param(one, "valve.dead_time_s[2]").identifiable);
}

// The threads share nothing a result depends on: one thread and two give the same fit, bit for bit (the first 10 %
// of the PRBS fitted, to keep the ThreadSanitizer pass short).
TEST(Identify, TheFitIsTheSameOnOneThreadAndOnTwo) {
  TempDir d("softankle-identify");
  IdentifyRequest req;
  req.logs = {protocol_log(d, "valve-prbs", 4)};
  req.holdout_fraction = 0.9;
  req.threads = 1;
  const IdentifyResult one = identify(req);
  req.threads = 2;
  const IdentifyResult two = identify(req);
  ASSERT_EQ(one.parameters.size(), two.parameters.size());
  for (std::size_t k = 0; k < one.parameters.size(); ++k) {
    EXPECT_EQ(one.parameters[k].value, two.parameters[k].value) << one.parameters[k].name;
    EXPECT_EQ(one.parameters[k].identifiable, two.parameters[k].identifiable) << one.parameters[k].name;
  }
}

TEST(Identify, TheFilesLoadAsFittedAndTheCommandSpeaksTheDocumentedJson) {
  TempDir d("softankle-identify");
  const std::string steps = protocol_log(d, "valve-steps", 5), chirp = protocol_log(d, "chirp", 5);
  const std::string out = (d.path / "out").string();
  const auto r = test::run_shell(std::string(SOFTANKLE_CLI) + " identify " + steps + " --validate " + chirp +
                                 " --out " + out + " --json --quiet");
  ASSERT_EQ(r.code, 0) << r.out;
  const auto j = nlohmann::json::parse(r.out);
  ASSERT_TRUE(j["parameters"].contains("valve.time_constant_s[2]"));
  for (const auto& [name, p] : j["parameters"].items()) {
    for (const char* key : {"value", "stderr", "ci95", "identifiable", "truth"}) EXPECT_TRUE(p.contains(key)) << name << " " << key;
    if (p["identifiable"].get<bool>()) {
      EXPECT_LE(p["ci95"][0].get<double>(), p["value"].get<double>()) << name;
      EXPECT_GE(p["ci95"][1].get<double>(), p["value"].get<double>()) << name;
    }
  }
  ASSERT_EQ(j["validation"]["signals"].size(), 3u);
  EXPECT_EQ(j["validation"]["signals"][0]["file"], chirp);
  EXPECT_GE(j["validation"]["min_fit_pct"].get<double>(), 90.0);
  EXPECT_EQ(j, nlohmann::json::parse(test::read_text(out + "/identification.json")));
  // robot.yaml loads as it is, with the fitted valve; truth.yaml makes the simulated robot that robot.
  const model::RobotParams robot = config::load_robot(out + "/robot.yaml");
  for (std::size_t b = 0; b < 6; ++b) {
    const double fitted = j["parameters"][fmt::format("valve.time_constant_s[{}]", b)]["value"].get<double>();
    EXPECT_NEAR(robot.valve.time_constant_s[b] * robot.valve.time_constant_scale, fitted, 1e-5 * fitted) << b;
  }
  EXPECT_NEAR(robot.valve.pressure_at_max_pa * 1e-5, j["parameters"]["valve.pressure_at_max_bar"]["value"].get<double>(),
              1e-5);
  const model::TruthOffsets truth = config::load_truth(out + "/truth.yaml");
  EXPECT_EQ(truth.valve_time_constant_scale, 1.0);
  // A run of the identified robot, as every command loads it.
  const auto sim = test::run_shell(std::string(SOFTANKLE_CLI) + " simulate " + SOFTANKLE_SOURCE_DIR +
                                   "/scenarios/ident-valve-steps.yaml --set scenario.robot=" + out +
                                   "/robot.yaml --set scenario.truth=" + out + "/truth.yaml --quiet --json --out " +
                                   (d.path / "again").string());
  ASSERT_EQ(sim.code, 0) << sim.out;
  const auto again = nlohmann::json::parse(sim.out);
  EXPECT_NEAR(again["truth"]["valve"]["time_constant_s"][2].get<double>(),
              j["parameters"]["valve.time_constant_s[2]"]["value"].get<double>(), 1e-5);
  // The report and the figure.
  const std::string report = test::read_text(out + "/report.md");
  EXPECT_NE(report.find("| `valve.dead_time_s[2]` [s]"), std::string::npos);
  EXPECT_NE(report.find("## Validation"), std::string::npos);
  EXPECT_EQ(test::read_text(out + "/valve.png").substr(1, 3), "PNG");
  // Twice into the same folder: refused without --overwrite.
  const auto again_out = test::run_shell(std::string(SOFTANKLE_CLI) + " identify " + steps + " --out " + out +
                                         " --quiet 2>&1");
  EXPECT_EQ(again_out.code, 2) << again_out.out;
}

TEST(Identify, BadInputIsNamed) {
  TempDir d("softankle-identify");
  const fs::path bad = d.path / "bad.csv";
  test::write_text(bad.string(), "t_s,vent,u1_V,u2_V,u3_V,p1_bar,p2_bar\n0,0,1,1,1,2,2\n");
  auto probs = test::problems_of([&] { (void)read_valve_log(bad.string()); });
  ASSERT_FALSE(probs.empty());
  EXPECT_EQ(probs[0].key, "p3_bar");
  EXPECT_EQ(probs[0].file, bad.string());
  // Not a regular file: refused before a byte is read (a FIFO without a writer would block a plain read).
  const fs::path fifo = d.path / "fifo.csv";
  ASSERT_EQ(::mkfifo(fifo.c_str(), 0600), 0);
  probs = test::problems_of([&] { (void)read_valve_log(fifo.string()); });
  ASSERT_FALSE(probs.empty());
  EXPECT_NE(probs[0].value.find("FIFO"), std::string::npos) << probs[0].message();
  // A measurement that is not one (NaN, or out of any regulator's reach): the row and the column.
  test::write_text(bad.string(), "t_s,vent,u1_V,u2_V,u3_V,p1_bar,p2_bar,p3_bar\n0,0,1,1,1,2,2,2\n0.001,0,1,1,1,2,nan,2\n");
  probs = test::problems_of([&] { (void)read_valve_log(bad.string()); });
  ASSERT_FALSE(probs.empty());
  EXPECT_EQ(probs[0].key, "p2_bar");
  EXPECT_EQ(probs[0].line, 3);
  test::write_text(bad.string(), "t_s,vent,u1_V,u2_V,u3_V,p1_bar,p2_bar,p3_bar\n0,0,1,1e308,1,2,2,2\n0.001,0,1,1,1,2,2,2\n");
  probs = test::problems_of([&] { (void)read_valve_log(bad.string()); });
  ASSERT_FALSE(probs.empty());
  EXPECT_EQ(probs[0].key, "u2_V");
  // Too short, and a gap.
  std::string text = "t_s,vent,u1_V,u2_V,u3_V,p1_bar,p2_bar,p3_bar\n";
  for (int k = 0; k < 500; ++k) text += fmt::format("{:.3f},0,1,1,1,2,2,2\n", k * 0.001);
  test::write_text(bad.string(), text);
  probs = test::problems_of([&] { (void)read_valve_log(bad.string()); });
  ASSERT_FALSE(probs.empty());
  EXPECT_NE(probs[0].issue.find("too short"), std::string::npos) << probs[0].message();
  for (int k = 600; k < 2000; ++k) text += fmt::format("{:.3f},0,1,1,1,2,2,2\n", k * 0.001);
  test::write_text(bad.string(), text);
  probs = test::problems_of([&] { (void)read_valve_log(bad.string()); });
  ASSERT_FALSE(probs.empty());
  EXPECT_NE(probs[0].issue.find("gap"), std::string::npos) << probs[0].message();
  EXPECT_EQ(probs[0].line, 502);
  // A model that does not exist, a platform's fit on a log without angles, and a holdout outside its range.
  IdentifyRequest req;
  req.logs = {bad.string()};
  req.model = "torque";
  probs = test::problems_of([&] { (void)identify(req); });
  ASSERT_FALSE(probs.empty());
  EXPECT_EQ(probs[0].key, "--model");
  req.model = "friction";
  probs = test::problems_of([&] { (void)identify(req); });
  ASSERT_FALSE(probs.empty());
  EXPECT_EQ(probs[0].key, "theta_deg") << probs[0].message();
  req.model = "valve";
  req.holdout_fraction = 0.95;
  probs = test::problems_of([&] { (void)identify(req); });
  ASSERT_FALSE(probs.empty());
  EXPECT_EQ(probs[0].key, "--holdout");
  // From the command line: exit 2 and the message (where the command line is built: not in the TSan pass).
  if (std::string(SOFTANKLE_CLI).empty()) return;
  const auto r = test::run_shell(std::string(SOFTANKLE_CLI) + " identify " + bad.string() + " --out " +
                                 (d.path / "o").string() + " --quiet 2>&1");
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.out.find("gap"), std::string::npos) << r.out;
}

}  // namespace
}  // namespace softankle::experiment

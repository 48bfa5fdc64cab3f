// `softankle identify --model muscle|hysteresis|friction` (docs/identification.md, "The platform's fit"): the
// platform's predictor is the plant's muscles and platform to the log's rounding; fitted to the simulated robot's
// static protocols, the truth is inside the 95 % interval of >= 90 % of the identifiable parameters over 10 seeds,
// with validation fit >= 90 %; the written robot file loads as fitted; the force laws are compared by AIC.
#include <fmt/format.h>
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>

#include "softankle/config/loader.hpp"
#include "softankle/core/error.hpp"
#include "softankle/experiment/identify.hpp"
#include "softankle/experiment/simulate.hpp"
#include "support/files.hpp"
#include "support/identify_logs.hpp"
#include "support/problems.hpp"
#include "support/temp_dir.hpp"

namespace softankle::experiment {
namespace {

namespace fs = std::filesystem;
using test::TempDir;
using test::param;
using test::protocol_log;

nlohmann::json summary_of(const std::string& log) {
  std::ifstream in(fs::path(log).parent_path() / "summary.json");
  return nlohmann::json::parse(in);
}

// The platform as summary.json records the plant's: the weighed body, each muscle's strength, the effects.
MechanicsModel true_platform(const std::string& log) {
  const auto j = summary_of(log);
  const auto& t = j["truth"];
  MechanicsModel m;
  m.robot = config::load_robot(j["robot_file"].get<std::string>());
  m.robot.body.inertia_O *= t["body"]["mass_kg"].get<double>() / m.robot.body.mass_kg;
  m.robot.body.mass_kg = t["body"]["mass_kg"].get<double>();
  for (int i = 0; i < 3; ++i) m.robot.body.com[i] = t["body"]["com_mm"][static_cast<std::size_t>(i)].get<double>() * 1e-3;
  for (std::size_t i = 0; i < 3; ++i) m.robot.muscle_force_scale[i] = t["muscle_force_scale"][i].get<double>();
  const auto& e = t["effects"];
  m.robot.effects.hysteresis_band = e["hysteresis_band"].get<double>();
  m.robot.effects.hysteresis_width = e["hysteresis_width"].get<double>();
  m.robot.effects.pulley_mu = e["pulley_mu"].get<double>();
  m.robot.effects.muscle_damping_ns_per_m = e["muscle_damping_ns_per_m"].get<double>();
  for (std::size_t a = 0; a < 2; ++a) {
    m.robot.effects.joint_coulomb[static_cast<Eigen::Index>(a)] = e["joint_coulomb_nm"][a].get<double>();
    m.robot.effects.joint_viscous[static_cast<Eigen::Index>(a)] = e["joint_viscous_nms_per_rad"][a].get<double>();
  }
  m.substeps = m.robot.integrator.substeps;
  return m;
}

// The log with its true pressures and angles in place of the measured ones (the simulated robot's own columns).
MechanicsLog with_true_channels(const std::string& path) {
  MechanicsLog log = read_mechanics_log(path);
  const auto true_p = read_valve_log(path).true_pressure_bar;
  for (std::size_t i = 0; i < 3; ++i) log.pressure_bar[i].assign(true_p[i].begin(), true_p[i].begin() + static_cast<std::ptrdiff_t>(log.size()));
  for (std::size_t a = 0; a < 2; ++a) log.angle_deg[a] = log.true_angle_deg[a];
  return log;
}

// The largest error of the 0.1-s means (the fit's residuals) of a prediction against the true angles, per angle.
std::array<double, 2> worst_block_error(const std::array<std::vector<double>, 2>& pred, const MechanicsLog& log) {
  std::array<double, 2> worst{0.0, 0.0};
  for (std::size_t a = 0; a < 2; ++a) {
    for (std::size_t b = 250; b + 100 <= log.size(); b += 100) {
      double e = 0.0;
      for (std::size_t k = b; k < b + 100; ++k) e += pred[a][k] - log.true_angle_deg[a][k];
      worst[a] = std::max(worst[a], std::abs(e / 100.0));
    }
  }
  return worst;
}

TEST(IdentifyPlatform, ThePredictorIsThePlantsPlatform) {
  TempDir d("softankle-identify-platform");
  for (const char* name : {"static-triangle", "friction"}) {
    const std::string path = protocol_log(d, name, 3);
    const MechanicsLog log = with_true_channels(path);
    ASSERT_FALSE(log.true_angle_deg[0].empty());
    const MechanicsModel truth = true_platform(path);
    const auto pred = predict_mechanics_angles(log, truth);
    {
      // The fit integrates with one RK4 step per period (the plant takes two): the same angles to 1e-5 deg.
      MechanicsModel one = truth;
      one.substeps = 1;
      const auto p1 = predict_mechanics_angles(log, one);
      double most = 0.0;
      for (std::size_t a = 0; a < 2; ++a) {
        for (std::size_t k = 0; k < log.size(); ++k) most = std::max(most, std::abs(p1[a][k] - pred[a][k]));
      }
      std::printf("%s: one step per period against two: %.2g deg at most\n", name, most);
      EXPECT_LT(most, 1e-5) << name;
    }
    // Sample for sample both angles are the plant's to 2e-4 deg (the median), and so are the 0.1-s means that the fit
    // compares. (Before the joint's friction opposed the velocity, the plant's roll had a self-excited oscillation
    // whose phase no prediction could follow, and the roll's means differed by up to 0.08 deg.)
    std::vector<double> e[2];
    for (std::size_t a = 0; a < 2; ++a) {
      for (std::size_t k = 0; k < log.size(); ++k) e[a].push_back(std::abs(pred[a][k] - log.true_angle_deg[a][k]));
      std::nth_element(e[a].begin(), e[a].begin() + static_cast<std::ptrdiff_t>(e[a].size() / 2), e[a].end());
    }
    const double median_theta = e[0][e[0].size() / 2], median_phi = e[1][e[1].size() / 2];
    const auto worst = worst_block_error(pred, log);
    std::printf("%s: median |error| theta %.2g, phi %.2g deg; worst 0.1-s mean error theta %.3g, phi %.3g deg\n", name,
                median_theta, median_phi, worst[0], worst[1]);
    EXPECT_LT(median_theta, 2e-4) << name;
    EXPECT_LT(median_phi, 2e-4) << name;
    EXPECT_LT(worst[0], 1e-3) << name;
    EXPECT_LT(worst[1], 1e-3) << name;
    // A wrong platform is visibly wrong: muscle 2 3 % stronger, or no hysteresis.
    MechanicsModel off = truth;
    off.robot.muscle_force_scale[1] *= 1.03;
    MechanicsModel smooth = truth;
    smooth.robot.effects.hysteresis = false;
    const auto miss_a = worst_block_error(predict_mechanics_angles(log, off), log);
    const auto miss_b = worst_block_error(predict_mechanics_angles(log, smooth), log);
    std::printf("%s: 3 %% stronger muscle 2: %.3g, %.3g deg; no hysteresis: %.3g, %.3g deg\n", name, miss_a[0], miss_a[1],
                miss_b[0], miss_b[1]);
    EXPECT_GT(std::max(miss_a[0] / worst[0], miss_a[1] / worst[1]), 4.0) << name;
    EXPECT_GT(std::max(miss_b[0] / worst[0], miss_b[1] / worst[1]), 4.0) << name;
  }
}

}  // namespace
}  // namespace softankle::experiment

namespace softankle::experiment {
namespace {

// Ten seeds (ten robots: each its own muscle strengths, regulator offsets and noise), the roll and the friction
// protocols fitted (their last 30 % held out), the weighed platform given: every identifiable parameter's truth is
// inside its 95 % interval for at least 90 % of the parameters over the seeds (docs/identification.md, "The
// platform's fit": 85 of 90), each estimate within its stated relative error (the joint's Coulomb friction within
// 15 %: on seed 5 it comes out 13 % low, the pressures' noise at the regulators' rests), and the validation fit >= 90 %.
TEST(IdentifyPlatform, RecoversTheSimulatedPlatformOverTenSeeds) {
  TempDir d("softankle-identify-platform");
  const std::vector<std::pair<std::string, double>> tolerance{
      {"muscle_force_scale[0]", 0.06},    {"muscle_force_ratio[1]", 0.002}, {"muscle_force_ratio[2]", 0.002},
      {"effects.hysteresis_band", 0.03},  {"effects.hysteresis_width", 0.04}, {"effects.pulley_mu", 0.03},
      {"effects.joint_coulomb_nm[0]", 0.15}, {"effects.joint_coulomb_nm[1]", 0.15}, {"muscle.sarosi.d", 0.001}};
  int inside = 0, counted = 0;
  for (std::uint64_t seed = 1; seed <= 10; ++seed) {
    IdentifyRequest req;
    req.logs = {protocol_log(d, "roll-triangle", seed), protocol_log(d, "friction", seed)};
    req.model = "muscle,hysteresis,friction";
    const auto body = summary_of(req.logs[0])["truth"]["body"];
    req.mass_kg = body["mass_kg"].get<double>();
    req.com_mm = Vec3(body["com_mm"][0].get<double>(), body["com_mm"][1].get<double>(), body["com_mm"][2].get<double>());
    const IdentifyResult r = identify(req);
    ASSERT_TRUE(r.has_truth);
    EXPECT_TRUE(r.has_mechanics);
    EXPECT_FALSE(r.has_valve);
    // The angles that move are predicted on the held-out data; the friction protocol's roll hardly moves and has no
    // fit percentage.
    EXPECT_GE(r.min_fit_pct, 90.0) << "seed " << seed;
    EXPECT_EQ(r.validation.size(), 4u);
    for (const auto& [name, tol] : tolerance) {
      const IdentifiedParameter& p = param(r, name);
      ASSERT_TRUE(p.truth.has_value()) << name;
      EXPECT_TRUE(p.identifiable) << name << " seed " << seed << ": " << p.note;
      EXPECT_NEAR(p.value, *p.truth, tol * std::abs(*p.truth)) << name << " seed " << seed;
      ++counted;
      inside += (*p.truth >= p.ci_lo && *p.truth <= p.ci_hi) ? 1 : 0;
      if (*p.truth < p.ci_lo || *p.truth > p.ci_hi) {
        std::printf("seed %d: %s %.6g [%.6g, %.6g] misses the truth %.6g\n", static_cast<int>(seed), name.c_str(),
                    p.value, p.ci_lo, p.ci_hi, *p.truth);
      }
    }
    // The viscous terms are held at the robot file's values, and said so.
    for (const char* name : {"effects.muscle_damping_ns_per_m", "effects.joint_viscous_nms_per_rad[0]"}) {
      EXPECT_FALSE(param(r, name).fitted) << name;
      EXPECT_NE(param(r, name).note.find("capstans"), std::string::npos) << name;
    }
    if (seed == 1) {
      // robot.yaml loads as fitted, and the simulated robot of robot.yaml and truth.yaml is the fitted platform.
      const auto files = write_identification(r, (d.path / "out").string(), false);
      const model::RobotParams back = config::load_robot(files.robot);
      for (std::size_t i = 0; i < 3; ++i) {
        EXPECT_NEAR(back.muscle_force_scale[i], r.mechanics.robot.muscle_force_scale[i], 1e-5);
      }
      EXPECT_NEAR(back.effects.pulley_mu, param(r, "effects.pulley_mu").value, 1e-6);
      EXPECT_NEAR(back.muscle.sarosi.d, param(r, "muscle.sarosi.d").value, 1e-6);
      EXPECT_EQ(back.muscle.sarosi.c, r.mechanics.robot.muscle.sarosi.c);  // the law's other coefficients as they were
      EXPECT_NEAR(back.body.mass_kg, *req.mass_kg, 1e-6);
      EXPECT_NEAR(back.body.com.x(), 5e-3, 1e-9);
      EXPECT_TRUE(fs::exists(files.platform_figure));
      EXPECT_TRUE(files.figure.empty());  // no valve fit, no valve figure
    }
  }
  std::printf("the truth inside the 95 %% interval: %d of %d\n", inside, counted);
  EXPECT_GE(10 * inside, 9 * counted) << inside << " of " << counted << " intervals hold the truth";
}

// The three force laws fitted to the same logs and compared by AIC: the simulated robot's own law (Sarosi's) wins.
TEST(IdentifyPlatform, TheForceLawsAreComparedByAic) {
  TempDir d("softankle-identify-platform");
  IdentifyRequest req;
  req.logs = {protocol_log(d, "roll-triangle", 4)};
  req.model = "muscle";
  req.law = "compare";
  // The platform weighed, as docs/identification.md asks: with its mass alone (the robot file's centre of mass, 5 mm
  // off), the common strength's interval is about as wide as its catalogue magnitude and it is held.
  const auto body = summary_of(req.logs[0])["truth"]["body"];
  req.mass_kg = body["mass_kg"].get<double>();
  req.com_mm = Vec3(body["com_mm"][0].get<double>(), body["com_mm"][1].get<double>(), body["com_mm"][2].get<double>());
  const IdentifyResult r = identify(req);
  ASSERT_EQ(r.laws.size(), 3u);
  int chosen = 0;
  for (const auto& l : r.laws) {
    std::printf("%s: AIC %.1f (RSS %.4g deg^2, %d parameters)\n", l.law.c_str(), l.aic, l.rss, l.parameters);
    chosen += l.chosen ? 1 : 0;
  }
  EXPECT_EQ(chosen, 1);
  EXPECT_TRUE(r.laws[0].chosen) << "sarosi";
  EXPECT_EQ(r.laws[0].law, "sarosi");
  EXPECT_LT(r.laws[0].aic, r.laws[1].aic - 10.0);
  EXPECT_LT(r.laws[0].aic, r.laws[2].aic - 10.0);
  EXPECT_EQ(r.mechanics.robot.muscle.kind, model::MuscleModelKind::kSarosi);
  // Each law is fitted with its own shape (Tondu-Lopez's alpha0 and k, Chou-Hannaford's thread length); Sarosi's d
  // beside the three strengths, and it finds its truth (the plant's law).
  EXPECT_EQ(r.laws[0].parameters, 4);
  const IdentifiedParameter& d_coeff = param(r, "muscle.sarosi.d");
  ASSERT_TRUE(d_coeff.truth.has_value());
  EXPECT_NEAR(d_coeff.value, *d_coeff.truth, 0.005 * std::abs(*d_coeff.truth));
}

TEST(IdentifyPlatform, BadInputIsNamed) {
  TempDir d("softankle-identify-platform");
  IdentifyRequest req;
  req.logs = {protocol_log(d, "roll-triangle", 1)};
  req.model = "muscle";
  req.mass_kg = 500.0;
  auto probs = test::problems_of([&] { (void)identify(req); });
  ASSERT_FALSE(probs.empty());
  EXPECT_EQ(probs[0].key, "--mass-kg");
  req.mass_kg.reset();
  req.law = "hill";
  probs = test::problems_of([&] { (void)identify(req); });
  ASSERT_FALSE(probs.empty());
  EXPECT_EQ(probs[0].key, "--law");
  req.law.clear();
  req.model = "muscle,torque";
  probs = test::problems_of([&] { (void)identify(req); });
  ASSERT_FALSE(probs.empty());
  EXPECT_EQ(probs[0].key, "--model");
  // A log of a run with a patient is not the platform alone.
  std::ifstream in(std::string(SOFTANKLE_SOURCE_DIR) + "/scenarios/ident-roll-triangle.yaml");
  std::stringstream text;
  text << in.rdbuf() << "subject:\n  id: 1\n";
  SimulateRequest sr;
  sr.scenario_path = (d.path / "roll-with-patient.yaml").string();
  test::write_text(sr.scenario_path, text.str());
  sr.out_dir = (d.path / "with-patient").string();
  (void)simulate(sr, config::default_controller_maker());
  req.logs = {sr.out_dir + "/log.csv"};
  req.model = "friction";
  probs = test::problems_of([&] { (void)identify(req); });
  ASSERT_FALSE(probs.empty());
  EXPECT_EQ(probs[0].key, "subject") << probs[0].message();
}

}  // namespace
}  // namespace softankle::experiment

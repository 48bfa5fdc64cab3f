#include "softankle/control/factory.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <stdexcept>
#include <string>

#include "control/ideal_plant.hpp"
#include "softankle/config/loader.hpp"

namespace softankle::control {
namespace {

namespace fs = std::filesystem;
using config::gains_check;
using config::load_controller_config;
using config::load_named_controller_config;
const model::RobotParams kRobot{};

std::string shipped(const std::string& name) {
  return std::string(SOFTANKLE_SOURCE_DIR) + "/config/controllers/" + name + ".yaml";
}

std::string read(const std::string& path) {
  std::ifstream in(path);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

/// Writes `text` to a fresh temporary file and returns its path.
std::string temp_file(const std::string& text, const std::string& stem) {
  const fs::path dir = fs::temp_directory_path() / "softankle_factory_test";
  fs::create_directories(dir);
  const fs::path p = dir / (stem + ".yaml");
  std::ofstream(p) << text;
  return p.string();
}

/// `text` with the value of the first line `<indent>key: value  # comment` replaced (the comment is kept).
std::string replace_value(std::string text, const std::string& key, const std::string& value) {
  std::size_t pos = 0;
  while ((pos = text.find(key + ":", pos)) != std::string::npos) {
    const std::size_t line_start = text.rfind('\n', pos) + 1;  // npos + 1 = 0 on the first line
    if (text.find_first_not_of(' ', line_start) == pos) break;
    pos += key.size();
  }
  EXPECT_NE(pos, std::string::npos) << key;
  if (pos == std::string::npos) return text;
  const std::size_t begin = pos + key.size() + 1;
  const std::size_t end = std::min(text.find('\n', begin), text.find('#', begin));
  return text.replace(begin, end - begin, " " + value + " ");
}

/// The shipped file `name` with the value of `key` replaced.
std::string edited(const std::string& name, const std::string& key, const std::string& value) {
  return replace_value(read(shipped(name)), key, value);
}

TEST(Factory, EveryShippedFileLoadsAndBuildsItsController) {
  for (const std::string name : {"bs-smc", "abs-smc", "pid", "actuator-pid"}) {
    const ControllerConfig c = load_controller_config(shipped(name));
    EXPECT_EQ(c.kind, name);
    EXPECT_FALSE(c.oracle);
    const auto ctl = make_controller(name, c, kRobot);
    EXPECT_STREQ(ctl->name(), name.c_str());
    for (const GainCondition& g : gain_conditions(c)) EXPECT_TRUE(g.holds) << name << ": " << g.name;
  }
}

// The shipped files hold the documented defaults (docs/controllers.md section 7 = default_controller_config()).
TEST(Factory, ShippedFilesHoldTheDocumentedDefaults) {
  for (const std::string name : {"bs-smc", "abs-smc"}) {
    const SmcConfig f = load_controller_config(shipped(name)).smc;
    const SmcConfig d = default_controller_config(name).smc;
    EXPECT_EQ(f.gains.c1, d.gains.c1) << name;
    EXPECT_EQ(f.gains.k1, d.gains.k1) << name;
    EXPECT_EQ(f.gains.h, d.gains.h) << name;
    EXPECT_EQ(f.gains.beta, d.gains.beta) << name;
    EXPECT_EQ(f.switching.function, d.switching.function) << name;
    EXPECT_EQ(f.switching.boundary_layer, d.switching.boundary_layer) << name;
    EXPECT_EQ(f.velocity.kind, d.velocity.kind) << name;
    EXPECT_EQ(f.velocity.cutoff_hz, d.velocity.cutoff_hz) << name;
    EXPECT_EQ(f.allocation.pretension_n, d.allocation.pretension_n) << name;
    EXPECT_EQ(f.allocation.pressure_min_pa, d.allocation.pressure_min_pa) << name;
    EXPECT_EQ(f.allocation.pressure_max_pa, d.allocation.pressure_max_pa) << name;
    if (name == "bs-smc") continue;
    EXPECT_EQ(f.observer.xi1, d.observer.xi1);
    EXPECT_EQ(f.observer.xi2, d.observer.xi2);
    EXPECT_EQ(f.observer.bound_nm, d.observer.bound_nm);
    EXPECT_EQ(f.adaptive.law, d.adaptive.law);
    EXPECT_EQ(f.adaptive.gamma, d.adaptive.gamma);
    EXPECT_EQ(f.adaptive.initial_delta, d.adaptive.initial_delta);
    EXPECT_EQ(f.adaptive.initial_delta, 0.0);  // the paper's integral from zero
    EXPECT_EQ(f.adaptive.max_delta, d.adaptive.max_delta);
    EXPECT_EQ(f.adaptive.dead_zone, d.adaptive.dead_zone);
    EXPECT_EQ(f.adaptive.leakage, d.adaptive.leakage);
    EXPECT_EQ(f.adaptive.freeze_when_saturated, d.adaptive.freeze_when_saturated);
  }
  const PidConfig pf = load_controller_config(shipped("pid")).pid, pd = default_controller_config("pid").pid;
  EXPECT_EQ(pf.kp, pd.kp);
  EXPECT_EQ(pf.ki, pd.ki);
  EXPECT_EQ(pf.kd, pd.kd);
  EXPECT_EQ(pf.integral_limit_nm, pd.integral_limit_nm);
  EXPECT_EQ(pf.gravity_compensation, pd.gravity_compensation);
  EXPECT_EQ(pf.use_observer, pd.use_observer);
  const ActuatorPidConfig af = load_controller_config(shipped("actuator-pid")).actuator_pid;
  const ActuatorPidConfig ad = default_controller_config("actuator-pid").actuator_pid;
  for (int i = 0; i < 3; ++i) {
    EXPECT_NEAR(af.kp[i], ad.kp[i], 1e-9 * ad.kp[i]);
    EXPECT_NEAR(af.ki[i], ad.ki[i], 1e-9 * ad.ki[i]);
    EXPECT_NEAR(af.kd[i], ad.kd[i], 1e-9 * ad.kd[i]);
    EXPECT_NEAR(af.integral_limit_pa[i], ad.integral_limit_pa[i], 1e-9 * ad.integral_limit_pa[i]);
  }
}

TEST(Factory, AbsSmcSharesTheGainsOfBsSmc) {
  const SmcConfig bs = load_controller_config(shipped("bs-smc")).smc;
  const SmcConfig abs = load_controller_config(shipped("abs-smc")).smc;
  EXPECT_EQ(abs.gains.c1, bs.gains.c1);
  EXPECT_EQ(abs.gains.k1, bs.gains.k1);
  EXPECT_EQ(abs.gains.h, bs.gains.h);
  EXPECT_EQ(abs.gains.beta, bs.gains.beta);
  EXPECT_EQ(abs.switching.function, bs.switching.function);
  EXPECT_EQ(abs.switching.boundary_layer, bs.switching.boundary_layer);
  EXPECT_EQ(abs.velocity.kind, bs.velocity.kind);
  EXPECT_EQ(abs.velocity.cutoff_hz, bs.velocity.cutoff_hz);
  EXPECT_EQ(abs.allocation.pretension_n, bs.allocation.pretension_n);
  EXPECT_EQ(abs.allocation.pressure_min_pa, bs.allocation.pressure_min_pa);
  EXPECT_EQ(abs.allocation.pressure_max_pa, bs.allocation.pressure_max_pa);
}

TEST(Factory, ValuesAndUnitsAreReadFromTheFile) {
  ControllerConfig c = load_controller_config(temp_file(edited("bs-smc", "h", "[7.5, 6.0]"), "h"));
  EXPECT_EQ(c.smc.gains.h, Vec2(7.5, 6.0));
  c = load_controller_config(temp_file(edited("bs-smc", "pressure_max_bar", "5.5"), "pmax"));
  EXPECT_DOUBLE_EQ(c.smc.allocation.pressure_max_pa, 5.5e5);
  c = load_controller_config(temp_file(edited("bs-smc", "function", "tanh"), "tanh"));
  EXPECT_EQ(c.smc.switching.function, SwitchingFunction::kTanh);
  c = load_controller_config(temp_file(edited("abs-smc", "law", "bounded"), "law"));
  EXPECT_EQ(c.smc.adaptive.law, AdaptiveLaw::kBounded);
  c = load_controller_config(temp_file(edited("actuator-pid", "kp_bar_per_mm", "[0.1, 0.2, 0.3]"), "kp"));
  EXPECT_NEAR(c.actuator_pid.kp[2], 3e7, 1e-6);  // 0.3 bar/mm = 3e7 Pa/m
  c = load_controller_config(temp_file(edited("pid", "filter", "tracking-differentiator"), "td"));
  EXPECT_EQ(c.pid.velocity.kind, VelocityFilterKind::kTrackingDifferentiator);
  EXPECT_FALSE(c.pid.use_observer);
  const std::string with_observer =
      read(shipped("pid")) + "observer:\n  xi1: [0.0, 0.0]\n  xi2: [0.1, 0.1]\n  bound_nm: [5.0, 5.0]\n";
  c = load_controller_config(temp_file(with_observer, "pid_obs"));
  EXPECT_TRUE(c.pid.use_observer);
  EXPECT_EQ(c.pid.observer.xi2, Vec2(0.1, 0.1));
}

TEST(Factory, AGainViolatingEq47IsAnErrorNamingTheGain) {
  // h (c1 + k1) - 1/4 = 0.02 * (4 + 6) - 0.25 < 0 on theta.
  const std::string path = temp_file(edited("bs-smc", "h", "[0.02, 5.0]"), "det");
  try {
    load_controller_config(path);
    FAIL() << "accepted";
  } catch (const softankle::Error& e) {
    ASSERT_EQ(e.problems().size(), 1u) << e.what();
    const softankle::Problem& p = e.problems()[0];
    EXPECT_EQ(p.key, "gains.h[0]");
    EXPECT_EQ(p.value, "0.02");
    EXPECT_NE(p.expected.find("eq. 47"), std::string::npos) << p.expected;
    EXPECT_NE(p.expected.find("gains.c1[0]"), std::string::npos) << p.expected;
    EXPECT_GT(p.line, 0);
  }
  // Several problems at once: a negative c1, an unknown key, an observer rate that is not positive.
  std::string text = edited("abs-smc", "c1", "[2.0, -1.0]");
  text = replace_value(text, "xi2", "[0.06, 0.0]");
  text += "bta: 3\n";
  try {
    load_controller_config(temp_file(text, "many"));
    FAIL() << "accepted";
  } catch (const softankle::Error& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("gains.c1[1]"), std::string::npos) << what;
    EXPECT_NE(what.find("observer.xi2[1]"), std::string::npos) << what;
    EXPECT_NE(what.find("bta"), std::string::npos) << what;
  }
}

TEST(Factory, GainsCheckListsEveryConditionWithoutThrowingOnViolations) {
  const auto ok = gains_check(shipped("bs-smc"));
  ASSERT_GE(ok.size(), 10u);
  for (const auto& g : ok) EXPECT_TRUE(g.holds) << g.name;
  const auto bad = gains_check(temp_file(edited("bs-smc", "h", "[0.02, 5.0]"), "det_check"));
  int failing = 0;
  for (const auto& g : bad) {
    if (g.holds) continue;
    ++failing;
    EXPECT_NE(g.name.find("det B[theta]"), std::string::npos);
    EXPECT_NEAR(g.value, 0.02 * (4.0 + 6.0) - 0.25, 1e-12);
  }
  EXPECT_EQ(failing, 1);
  EXPECT_THROW(gains_check(temp_file(read(shipped("pid")) + "kp: 1\n", "unknown")), softankle::Error);
  EXPECT_THROW(gains_check("/nonexistent/bs-smc.yaml"), softankle::Error);
  EXPECT_FALSE(gains_check(shipped("actuator-pid")).empty());
}

TEST(Factory, NamesOraclesAndMismatches) {
  const std::vector<std::string> expected = {"bs-smc",        "abs-smc",        "abs-smc-bounded",
                                             "pid",           "actuator-pid",   "bs-smc-oracle",
                                             "abs-smc-oracle", "abs-smc-bounded-oracle"};
  EXPECT_EQ(controller_names(), expected);
  EXPECT_EQ(default_controller_config("abs-smc-bounded-oracle").smc.adaptive.law, AdaptiveLaw::kBounded);
  EXPECT_EQ(default_controller_config("abs-smc").smc.adaptive.law, AdaptiveLaw::kPaper);
  EXPECT_THROW(default_controller_config("pid-oracle"), std::invalid_argument);
  for (const auto& name : controller_names()) {
    const ControllerConfig c = default_controller_config(name);
    const auto ctl = make_controller(name, c, kRobot);
    EXPECT_STREQ(ctl->name(), name.c_str());
  }
  ControllerConfig c = default_controller_config("abs-smc");
  c.oracle = true;  // the flag marks it too
  EXPECT_STREQ(make_controller("abs-smc", c, kRobot)->name(), "abs-smc-oracle");
  EXPECT_TRUE(default_controller_config("bs-smc-oracle").oracle);
  EXPECT_TRUE(load_named_controller_config("bs-smc-oracle").oracle);
  EXPECT_EQ(load_named_controller_config("actuator-pid").kind, "actuator-pid");
  // abs-smc-bounded: abs-smc's file with the bounded law, and nothing else different.
  const ControllerConfig bounded = load_named_controller_config("abs-smc-bounded");
  const ControllerConfig paper = load_named_controller_config("abs-smc");
  EXPECT_EQ(bounded.kind, "abs-smc");
  EXPECT_EQ(bounded.smc.adaptive.law, AdaptiveLaw::kBounded);
  EXPECT_EQ(paper.smc.adaptive.law, AdaptiveLaw::kPaper);
  EXPECT_EQ(bounded.smc.gains.h, paper.smc.gains.h);
  EXPECT_EQ(bounded.smc.observer.xi2, paper.smc.observer.xi2);
  EXPECT_EQ(bounded.smc.adaptive.max_delta, paper.smc.adaptive.max_delta);
  EXPECT_STREQ(make_controller("abs-smc-bounded", bounded, kRobot)->name(), "abs-smc-bounded");
  EXPECT_THROW(make_controller("abs-smc-bounded", paper, kRobot), std::invalid_argument);
  EXPECT_TRUE(load_named_controller_config("abs-smc-bounded-oracle").oracle);
  EXPECT_THROW(make_controller("abs-smc", default_controller_config("bs-smc"), kRobot), std::invalid_argument);
  EXPECT_THROW(make_controller("lqr", default_controller_config("bs-smc"), kRobot), std::invalid_argument);
  EXPECT_THROW(default_controller_config("pid-oracle"), std::invalid_argument);
  c = default_controller_config("pid");
  c.oracle = true;
  EXPECT_THROW(make_controller("pid", c, kRobot), std::invalid_argument);
  c = default_controller_config("bs-smc");
  c.smc.gains.k1[1] = 0.0;
  EXPECT_THROW(make_controller("bs-smc", c, kRobot), std::invalid_argument);
}

TEST(Factory, AFactoryControllerIsTheDirectlyBuiltOne) {
  const ControllerConfig c = load_controller_config(shipped("abs-smc"));
  const auto a = make_controller("abs-smc", c, kRobot);
  SmcController b(SmcVariant::kAbsSmc, c.smc, kRobot);
  test::IdealRunOptions o;
  o.duration_s = 2.0;
  const auto ref = [](double t) { return test::paper_sine(t); };
  const test::IdealRun ra = test::run_ideal(*a, kRobot, ref, o, true);
  const test::IdealRun rb = test::run_ideal(b, kRobot, ref, o, true);
  EXPECT_EQ(ra.out.back().command.voltage_v, rb.out.back().command.voltage_v);
}

}  // namespace
}  // namespace softankle::control

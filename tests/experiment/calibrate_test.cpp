// `softankle calibrate` and `reproduce --uncertainty` (docs/calibration.md): the ranges hold the shipped robot; the
// figure error is the log-ratio in units of 30 %; the discrepancy weights the groups equally; a
// calibration keeps the closest robots that finished, each reproducible from what it wrote; the reproduction over
// the sample reports each Table-7 figure's median and 90 % interval beside the unchanged keys; bad input is named.
#include "softankle/experiment/calibrate.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <functional>
#include <nlohmann/json.hpp>
#include <set>
#include <stdexcept>
#include <string>

#include "softankle/config/loader.hpp"
#include "softankle/core/error.hpp"
#include "softankle/experiment/report.hpp"
#include "support/files.hpp"
#include "support/problems.hpp"
#include "support/temp_dir.hpp"

namespace softankle::experiment {
namespace {

namespace fs = std::filesystem;
using test::TempDir;

TEST(Calibrate, ARangeIsUniformOrLogUniform) {
  UncertainParameter lin{"truth.mass_scale", 1.0, 1.3, false, 1, "-", ""};
  UncertainParameter lg{"robot.effects.pulley_mu", 0.05, 0.2, true, 2, "-", ""};
  EXPECT_DOUBLE_EQ(lin.at(0.0), 1.0);
  EXPECT_DOUBLE_EQ(lin.at(0.5), 1.15);
  EXPECT_NEAR(lg.at(0.0), 0.05, 1e-15);
  EXPECT_NEAR(lg.at(0.5), 0.1, 1e-15);  // the geometric mean
  EXPECT_NEAR(lg.at(1.0), 0.2, 1e-15);
  EXPECT_EQ(lin.text(1.25), "1.25");
  EXPECT_EQ(lg.text(0.1), "[0.1, 0.1]");  // repeat 2: both axes
  // Every shipped range holds the shipped robot's value, and the overrides load.
  const auto& ps = uncertain_parameters();
  std::vector<double> mid;
  for (const auto& p : ps) {
    EXPECT_LT(p.from, p.to) << p.key;
    EXPECT_FALSE(p.source.empty()) << p.key;
    mid.push_back(p.at(0.5));
  }
  const config::Overrides ov = parameter_overrides(ps, mid);
  ASSERT_EQ(ov.size(), ps.size());
  EXPECT_NO_THROW(config::load_robot(config::config_path("robot.yaml"), config::overrides_of(ov, "robot")));
  const auto truth = config::load_truth(config::config_path("truth.yaml"), config::overrides_of(ov, "truth"));
  EXPECT_NEAR(truth.mass_scale, 1.15, 1e-6);
  const auto shipped = config::load_truth(config::config_path("truth.yaml"));
  const auto robot = config::load_robot(config::config_path("robot.yaml"));
  auto inside = [&ps](const std::string& key, double v) {
    for (const auto& p : ps) {
      if (p.key == key) return p.from <= v && v <= p.to;
    }
    return false;
  };
  EXPECT_TRUE(inside("truth.mass_scale", shipped.mass_scale));
  EXPECT_TRUE(inside("truth.muscle_force_scale", shipped.muscle_force_scale));
  EXPECT_TRUE(inside("truth.valve_time_constant_scale", shipped.valve_time_constant_scale));
  EXPECT_TRUE(inside("robot.effects.hysteresis_band", robot.effects.hysteresis_band));
  EXPECT_TRUE(inside("robot.effects.muscle_damping_ns_per_m", robot.effects.muscle_damping_ns_per_m));
  EXPECT_TRUE(inside("robot.effects.pulley_mu", robot.effects.pulley_mu));
  EXPECT_TRUE(inside("robot.effects.joint_coulomb_nm", robot.effects.joint_coulomb[0]));
  EXPECT_TRUE(inside("robot.effects.joint_viscous_nms_per_rad", robot.effects.joint_viscous[0]));
}

TEST(Calibrate, TheFigureErrorIsTheLogRatioInUnitsOfThirtyPercent) {
  EXPECT_NEAR(figure_error(1.3 * 2.0, 2.0, false, false), 1.0, 1e-12);
  EXPECT_NEAR(figure_error(2.0 / 1.3, 2.0, false, false), -1.0, 1e-12);
  EXPECT_NEAR(figure_error(2.0, 2.0, false, false), 0.0, 1e-15);
  // A bound counts only above it.
  EXPECT_EQ(figure_error(0.1, 0.5, true, false), 0.0);
  EXPECT_NEAR(figure_error(0.65, 0.5, true, false), 1.0, 1e-12);
  // A change in % compares 1 + change: +20.9 % against 1.3 x 1.209.
  EXPECT_NEAR(figure_error(100.0 * (1.3 * 1.209 - 1.0), 20.9, false, true), 1.0, 1e-12);
  EXPECT_NEAR(figure_error(-20.0, -20.0, false, true), 0.0, 1e-12);
  // What cannot be compared, and anything farther than the cap, counts as the cap.
  EXPECT_EQ(figure_error(std::nan(""), 2.0, false, false), kErrorCap);
  EXPECT_EQ(figure_error(0.0, 2.0, false, false), kErrorCap);
  EXPECT_EQ(figure_error(-150.0, 20.9, false, true), kErrorCap);
  EXPECT_EQ(figure_error(1e6, 2.0, false, false), kErrorCap);
  EXPECT_EQ(figure_error(1e-9, 2.0, false, false), -kErrorCap);
}

TEST(Calibrate, TheDiscrepancyWeightsTheGroupsEqually) {
  std::vector<FigureCompare> f;
  for (int i = 0; i < 60; ++i) f.push_back({"s", FigureGroup::kSine, 1.0, 1.3, false, false, 1.0});
  f.push_back({"t", FigureGroup::kStep, 1.0, 1.69, false, false, 2.0});
  Discrepancy d = discrepancy(f);
  EXPECT_DOUBLE_EQ(d.sine, 1.0);
  EXPECT_DOUBLE_EQ(d.step, 2.0);
  EXPECT_TRUE(std::isnan(d.resistance));
  EXPECT_DOUBLE_EQ(d.total, std::sqrt((1.0 + 4.0) / 2.0));
  EXPECT_EQ(d.within, 60);
  EXPECT_EQ(d.figures, 61);
  f.push_back({"r", FigureGroup::kResistance, 1.0, 1.0, false, false, -3.0});
  d = discrepancy(f);
  EXPECT_DOUBLE_EQ(d.total, std::sqrt((1.0 + 4.0 + 9.0) / 3.0));
}

TEST(Calibrate, IntervalsAreThePercentilesOfTheFiniteValues) {
  std::vector<double> v;
  for (int i = 100; i >= 0; --i) v.push_back(i);
  v.push_back(std::nan(""));
  const Interval i = interval_of(v);
  EXPECT_EQ(i.n, 101u);
  EXPECT_DOUBLE_EQ(i.median, 50.0);
  EXPECT_DOUBLE_EQ(i.p05, 5.0);
  EXPECT_DOUBLE_EQ(i.p95, 95.0);
  const Interval two = interval_of({1.0, 3.0});
  EXPECT_DOUBLE_EQ(two.median, 2.0);
  EXPECT_DOUBLE_EQ(two.p05, 1.1);
  EXPECT_TRUE(std::isnan(interval_of({}).median));
}

// Short runs of the paper's experiments (a 4-s sine period, one evaluated period) for the end-to-end tests.
ProtocolOverrides short_protocol() {
  ProtocolOverrides p;
  p.frequency_hz = 0.25;
  p.periods = 1;
  return p;
}

// Every key of `j` as a path ("table7.bs-smc.no_subject.me_pct"), arrays by their first element.
void keys_of(const nlohmann::json& j, const std::string& at, std::set<std::string>* out) {
  if (j.is_object()) {
    for (const auto& [k, v] : j.items()) {
      out->insert(at + "." + k);
      keys_of(v, at + "." + k, out);
    }
  } else if (j.is_array() && !j.empty()) {
    keys_of(j.front(), at + "[]", out);
  }
}

TEST(Calibrate, KeepsTheClosestFinishedRobotsAndTheSampleReproducesThem) {
  TempDir dir("softankle-calibrate");
  CalibrationOptions o;
  o.out_dir = (dir.path / "cal").string();
  o.sets = 10;
  o.accept_fraction = 0.5;
  o.seed = 3;
  o.overrides = short_protocol();
  o.parameters = {{"truth.mass_scale", 1.05, 1.25, false, 1, "-", "test"},
                  {"robot.effects.muscle_damping_ns_per_m", 120.0, 250.0, true, 1, "N s/m", "test"},
                  {"robot.effects.joint_coulomb_nm", 0.03, 0.08, true, 2, "N m", "test"}};
  const auto maker = config::default_controller_maker();
  const CalibrationResult r = calibrate(o, maker);
  ASSERT_EQ(r.sets.size(), 10u);
  ASSERT_EQ(r.accepted.size(), 5u);
  // Every robot's values inside its ranges, its seed the draw's seed + its index.
  for (std::size_t i = 0; i < r.sets.size(); ++i) {
    EXPECT_EQ(r.sets[i].seed, o.seed + i);
    for (std::size_t k = 0; k < o.parameters.size(); ++k) {
      EXPECT_GE(r.sets[i].values[k], o.parameters[k].from);
      EXPECT_LE(r.sets[i].values[k], o.parameters[k].to);
    }
  }
  // The accepted are finished, closest first, and no finished robot left out is closer than the tolerance.
  for (std::size_t a = 0; a < r.accepted.size(); ++a) {
    const auto& s = r.sets[r.accepted[a]];
    EXPECT_TRUE(s.completed && s.accepted);
    if (a > 0) {
      EXPECT_LE(r.sets[r.accepted[a - 1]].discrepancy.total, s.discrepancy.total);
    }
  }
  EXPECT_EQ(r.tolerance, r.sets[r.accepted.back()].discrepancy.total);
  for (const auto& s : r.sets) {
    if (!s.accepted && s.completed) {
      EXPECT_GE(s.discrepancy.total, r.tolerance);
    }
  }
  // The robots differ from one another and from the shipped one: the overrides reach the plant.
  EXPECT_NE(r.sets[0].figures.front().ours, r.sets[1].figures.front().ours);
  EXPECT_NE(r.shipped.figures.front().ours, r.sets[r.accepted.front()].figures.front().ours);
  // Tables 1, 2, 4, 5 (60), the step (3), the resistance test (6).
  EXPECT_EQ(r.shipped.figures.size(), 69u);

  // The closest robot again from the written sample: the same overrides and seed give the same figures.
  const CalibrationSample sample = load_calibration_sample(o.out_dir);
  ASSERT_EQ(sample.robots.size(), 5u);
  EXPECT_EQ(sample.robots[0].seed, r.sets[r.accepted[0]].seed);
  ReproduceOptions ro;
  ro.controllers = {"bs-smc"};
  ro.overrides = short_protocol();
  ro.overrides.seed = sample.robots[0].seed;
  ro.model_overrides = sample.robots[0].overrides;
  ro.write_logs = false;
  ro.figures = false;
  const auto again = compare_to_paper(run_experiments(ro, maker));
  ASSERT_EQ(again.size(), r.sets[r.accepted[0]].figures.size());
  for (std::size_t f = 0; f < again.size(); ++f) {
    EXPECT_EQ(again[f].ours, r.sets[r.accepted[0]].figures[f].ours) << again[f].name;
  }
  for (const char* file : {"report.md", "calibration.json", "sample.json"}) {
    EXPECT_TRUE(fs::is_regular_file(fs::path(o.out_dir) / file)) << file;
  }
  const auto cj = nlohmann::json::parse(std::ifstream(fs::path(o.out_dir) / "calibration.json"));
  EXPECT_EQ(cj["sets"].size(), 10u);
  EXPECT_EQ(cj["accepted"].size(), 5u);
  EXPECT_FALSE(fs::exists(fs::path(o.out_dir) / "robots.jsonl"));  // removed once every robot is in calibration.json

  // Killed after some robots (a progress call that throws), then run again into the same folder: only the other
  // robots run, and the result is the uninterrupted one's.
  CalibrationOptions killed = o;
  killed.out_dir = (dir.path / "killed").string();
  std::size_t calls = 0;
  EXPECT_THROW(calibrate(killed, maker, [&](std::size_t, std::size_t, const std::string&) {
                 if (++calls == 4) throw std::runtime_error("killed");
               }),
               std::runtime_error);
  const fs::path journal = fs::path(killed.out_dir) / "robots.jsonl";
  ASSERT_TRUE(fs::is_regular_file(journal));
  EXPECT_FALSE(fs::exists(fs::path(killed.out_dir) / "calibration.json"));
  std::ofstream(journal, std::ios::app) << "{\"k\": 7, \"seed\"";  // a line cut short, as a kill mid-write leaves it
  std::size_t ran = 0;
  const CalibrationResult resumed =
      calibrate(killed, maker, [&](std::size_t, std::size_t, const std::string&) { ++ran; });
  EXPECT_GE(resumed.resumed, 4u);
  EXPECT_EQ(ran + resumed.resumed, o.sets + 1);
  EXPECT_EQ(resumed.accepted, r.accepted);
  EXPECT_EQ(resumed.shipped.discrepancy.total, r.shipped.discrepancy.total);
  for (std::size_t i = 0; i < r.sets.size(); ++i) {
    EXPECT_EQ(resumed.sets[i].values, r.sets[i].values) << i;
    EXPECT_EQ(resumed.sets[i].discrepancy.total, r.sets[i].discrepancy.total) << i;
    EXPECT_EQ(resumed.sets[i].stopped_by, r.sets[i].stopped_by) << i;
  }
  auto without_wall = [](const std::string& file) {
    auto j = nlohmann::json::parse(std::ifstream(file));
    j.erase("wall_s");
    return j;
  };
  EXPECT_EQ(without_wall(resumed.json_path), without_wall(r.json_path));
  EXPECT_EQ(test::read_text(resumed.sample_path), test::read_text(r.sample_path));
  // The array tasks of --slurm: parts 0/2 and 1/2 into one folder write only their shards; the whole calibration
  // then takes their robots, runs none, and gives the uninterrupted result.
  CalibrationOptions parted = o;
  parted.out_dir = (dir.path / "parts").string();
  for (std::size_t i = 0; i < 2; ++i) {
    CalibrationOptions one = parted;
    one.part = i;
    one.parts = 2;
    const CalibrationResult pr = calibrate(one, maker);
    EXPECT_TRUE(pr.part_only);
    EXPECT_EQ(pr.ran, i == 0 ? 6u : 5u);  // robots 0, 2, ..., 10; 1, 3, ..., 9
    EXPECT_TRUE(fs::is_regular_file(calibration_shard_file(parted.out_dir, i)));
    EXPECT_FALSE(fs::exists(fs::path(parted.out_dir) / "calibration.json"));
  }
  const CalibrationResult whole = calibrate(parted, maker);
  EXPECT_EQ(whole.ran, 0u);
  EXPECT_EQ(whole.resumed, o.sets + 1);
  EXPECT_EQ(without_wall(whole.json_path), without_wall(r.json_path));
  EXPECT_FALSE(fs::exists(fs::path(parted.out_dir) / "shards"));
  // Another calibration's progress file is refused, naming it; --overwrite starts again.
  CalibrationOptions other = o;
  other.out_dir = (dir.path / "other").string();
  fs::create_directories(other.out_dir);
  std::ofstream(fs::path(other.out_dir) / "robots.jsonl") << "{\"calibration\": {\"sets\": 3}}\n";
  const auto ps = test::problems_of([&] { calibrate(other, maker); });
  ASSERT_EQ(ps.size(), 1u);
  EXPECT_EQ(ps[0].file, (fs::path(other.out_dir) / "robots.jsonl").string());
  EXPECT_NE(ps[0].message().find("another calibration's"), std::string::npos) << ps[0].message();

  // The reproduction over the sample: Table 7's keys as before, and beside each its interval over robots x seeds.
  ReproduceOptions plain;
  plain.experiments = {Experiment::kSineNoSubject, Experiment::kStep};
  plain.overrides = short_protocol();
  plain.write_logs = false;
  plain.figures = false;
  plain.out_dir = (dir.path / "plain").string();
  ReproduceOptions withu = plain;
  withu.out_dir = (dir.path / "withu").string();
  withu.uncertainty_dir = o.out_dir;
  withu.uncertainty_seeds = 2;
  const ReproduceResult a = reproduce(plain, maker);
  const ReproduceResult b = reproduce(withu, maker);
  ASSERT_TRUE(b.uncertainty.has_value());
  EXPECT_EQ(b.uncertainty->sets, 5u);
  EXPECT_EQ(b.uncertainty->runs, 5u * 2u * 2u * 2u);  // robots x seeds x controllers x experiments
  const auto ja = nlohmann::json::parse(std::ifstream(fs::path(plain.out_dir) / "summary.json"));
  const auto jb = nlohmann::json::parse(std::ifstream(fs::path(withu.out_dir) / "summary.json"));
  std::set<std::string> ka, kb;
  keys_of(ja, "", &ka);
  keys_of(jb, "", &kb);
  for (const auto& k : ka) EXPECT_TRUE(kb.count(k)) << "key lost: " << k;
  for (const std::string c : {"bs-smc", "abs-smc"}) {
    const auto& t = jb["table7"][c]["no_subject"];
    EXPECT_EQ(t["me_pct"], ja["table7"][c]["no_subject"]["me_pct"]) << c;  // the default robot's figure unchanged
    ASSERT_TRUE(t.contains("me_pct_interval")) << c;
    const auto& iv = t["me_pct_interval"];
    EXPECT_LE(iv["p05"].get<double>(), iv["median"].get<double>());
    EXPECT_LE(iv["median"].get<double>(), iv["p95"].get<double>());
    EXPECT_LT(iv["p05"].get<double>(), iv["p95"].get<double>()) << "ten robot-seed pairs give one value";
    // The median is the median of the ten runs made independently here.
    std::vector<double> me;
    for (const auto& robot : sample.robots) {
      for (std::uint64_t k = 0; k < 2; ++k) {
        ReproduceOptions one = plain;
        one.controllers = {c};
        one.model_overrides = robot.overrides;
        one.overrides.seed = robot.seed + 1000 * k;
        me.push_back(table7_row(run_experiments(one, maker), c).no_subject.me_pct);
      }
    }
    EXPECT_DOUBLE_EQ(iv["median"].get<double>(), interval_of(me).median) << c;
  }
  // Tables 1 and 2 (no subject) and the step's three figures, among them the delay's bound.
  const auto& ub = jb["uncertainty"]["controllers"]["bs-smc"];
  EXPECT_EQ(ub["of"], 13);
  int bounds = 0, covered = 0;
  for (const auto& f : ub["figures"]) {
    bounds += f["paper_is_upper_bound"].get<bool>();
    const bool in = f["paper_is_upper_bound"].get<bool>()
                        ? f["p05"].get<double>() <= f["paper_bs_smc"].get<double>()
                        : f["p05"].get<double>() <= f["paper_bs_smc"].get<double>() &&
                              f["paper_bs_smc"].get<double>() <= f["p95"].get<double>();
    EXPECT_EQ(f["covers_paper"].get<bool>(), in) << f["name"];
    covered += in;
  }
  EXPECT_EQ(bounds, 1);
  EXPECT_EQ(ub["covered"], covered);
  std::ifstream rep(fs::path(withu.out_dir) / "report.md");
  const std::string text((std::istreambuf_iterator<char>(rep)), std::istreambuf_iterator<char>());
  EXPECT_NE(text.find("## Uncertainty: the calibrated sample"), std::string::npos);
}

// reproduce --uncertainty as tasks of a journal (robot x seed): an array task's part writes only its shard; a whole
// run takes the parts' tasks (a last line cut short by a kill left out), runs the others and gives the summary of an
// uninterrupted run byte for byte, then removes the journals; a journal of other options is refused, naming it.
TEST(Calibrate, AReproductionOverTheSampleResumesFromItsJournalsAndItsParts) {
  TempDir dir("softankle-uncertainty");
  const std::string sample = test::write_text(
      dir.path / "sample.json",
      R"({"robots": [{"seed": 2, "overrides": {"truth.mass_scale": "1.1"}},
                     {"seed": 9, "overrides": {"truth.mass_scale": "1.2"}}]})");
  const auto maker = config::default_controller_maker();
  ReproduceOptions o;
  o.experiments = {Experiment::kStep};
  o.subjects = {};
  o.overrides = short_protocol();
  o.write_logs = false;
  o.figures = false;
  o.uncertainty_dir = sample;
  o.uncertainty_seeds = 2;  // 4 tasks
  ReproduceOptions straight = o;
  straight.out_dir = (dir.path / "straight").string();
  const ReproduceResult a = reproduce(straight, maker);
  ASSERT_TRUE(a.uncertainty.has_value());
  EXPECT_EQ(a.uncertainty->ran, 4u);
  EXPECT_EQ(a.uncertainty->resumed, 0u);
  EXPECT_FALSE(fs::exists(fs::path(straight.out_dir) / "uncertainty.jsonl"));

  ReproduceOptions part = o;
  part.out_dir = (dir.path / "parted").string();
  part.uncertainty_part = 1;
  part.uncertainty_parts = 2;
  const ReproduceResult p = reproduce(part, maker);
  ASSERT_TRUE(p.uncertainty.has_value());
  EXPECT_TRUE(p.uncertainty->part_only);
  EXPECT_EQ(p.uncertainty->ran, 2u);  // tasks 1 and 3
  EXPECT_TRUE(p.uncertainty->controllers.empty());
  EXPECT_FALSE(fs::exists(fs::path(part.out_dir) / "summary.json"));
  const fs::path shard = fs::path(part.out_dir) / "shards" / "uncertainty-1.jsonl";
  ASSERT_TRUE(fs::is_regular_file(shard));
  // Run again, the part finds its tasks done.
  EXPECT_EQ(reproduce(part, maker).uncertainty->ran, 0u);
  std::ofstream(shard, std::ios::app) << R"({"k": 0, "runs": 2, "controll)";  // a kill in the middle of a line

  ReproduceOptions whole = o;
  whole.out_dir = part.out_dir;
  const ReproduceResult b = reproduce(whole, maker);
  ASSERT_TRUE(b.uncertainty.has_value());
  EXPECT_EQ(b.uncertainty->resumed, 2u);
  EXPECT_EQ(b.uncertainty->ran, 2u);
  EXPECT_EQ(test::read_text(fs::path(whole.out_dir) / "summary.json"),
            test::read_text(fs::path(straight.out_dir) / "summary.json"));
  EXPECT_FALSE(fs::exists(fs::path(whole.out_dir) / "shards"));
  EXPECT_FALSE(fs::exists(fs::path(whole.out_dir) / "uncertainty.jsonl"));

  // A journal of another reproduction (its seeds differ) in the folder: refused, naming the file; nothing runs.
  ReproduceOptions other = o;
  other.out_dir = (dir.path / "other").string();
  fs::create_directories(fs::path(other.out_dir) / "shards");
  test::write_text(fs::path(other.out_dir) / "shards" / "uncertainty-0.jsonl", "{\"uncertainty\": {\"seeds\": 9}}\n");
  const auto ps = test::problems_of([&] { reproduce(other, maker); });
  ASSERT_EQ(ps.size(), 1u);
  EXPECT_EQ(ps[0].file, (fs::path(other.out_dir) / "shards" / "uncertainty-0.jsonl").string());
  EXPECT_FALSE(fs::exists(fs::path(other.out_dir) / "summary.json"));
  EXPECT_NE(ps[0].message().find("another uncertainty reproduction's"), std::string::npos) << ps[0].message();
  // --part needs --uncertainty and I < C.
  ReproduceOptions bad = o;
  bad.out_dir = (dir.path / "bad").string();
  bad.uncertainty_part = 2;
  bad.uncertainty_parts = 2;
  EXPECT_THROW(validate(bad), Error);
  bad.uncertainty_part = 0;
  bad.uncertainty_dir.clear();
  EXPECT_THROW(validate(bad), Error);
}

// The shipped calibration (config/calibration) is this build's: its closest robot, run again through the full
// experiments, has the discrepancy that calibration.json recorded. When the plant or BS-SMC's gains change, this
// fails: run `softankle calibrate --out config/calibration --overwrite` and commit its files (docs/calibration.md).
TEST(Calibrate, TheShippedSampleIsThisBuildsCalibration) {
  const CalibrationSample sample = load_calibration_sample(shipped_calibration_dir());
  ASSERT_GE(sample.robots.size(), 20u);
  const auto cj = nlohmann::json::parse(std::ifstream(fs::path(shipped_calibration_dir()) / "calibration.json"));
  const auto& first = cj["sets"][cj["accepted"][0].get<std::size_t>()];
  ASSERT_EQ(first["seed"].get<std::uint64_t>(), sample.robots[0].seed);
  // The sample's parameters are the ones the code draws, in its ranges.
  ASSERT_EQ(cj["parameters"].size(), uncertain_parameters().size());
  for (std::size_t k = 0; k < uncertain_parameters().size(); ++k) {
    const auto& p = uncertain_parameters()[k];
    EXPECT_EQ(cj["parameters"][k]["key"], p.key);
    const double v = first["values"][p.key].get<double>();
    EXPECT_TRUE(p.from <= v && v <= p.to) << p.key << " = " << v;
  }
  ReproduceOptions ro;
  ro.controllers = {"bs-smc"};
  ro.overrides.seed = sample.robots[0].seed;
  ro.model_overrides = sample.robots[0].overrides;
  ro.write_logs = false;
  ro.figures = false;
  const Discrepancy d = discrepancy(compare_to_paper(run_experiments(ro, config::default_controller_maker())));
  EXPECT_NEAR(d.total, first["discrepancy"]["total"].get<double>(), 1e-9)
      << "config/calibration is stale: run softankle calibrate --out config/calibration --overwrite";
  EXPECT_EQ(d.within, first["discrepancy"]["within_30pct"].get<int>());
}

TEST(Calibrate, BadInputIsNamed) {
  TempDir dir("softankle-calibrate-bad");
  CalibrationOptions o;
  o.out_dir = (dir.path / "x").string();
  o.sets = 5;
  o.accept_fraction = 0.0;
  o.target = "paper-abs-smc";
  o.part = 3;
  o.parts = 2;
  auto ps = test::problems_of([&] { validate(o); });
  std::set<std::string> keys;
  for (const auto& p : ps) keys.insert(p.key);
  EXPECT_TRUE(keys.count("--sets") && keys.count("--accept") && keys.count("--target") && keys.count("--part"));

  EXPECT_THROW(load_calibration_sample((dir.path / "missing").string()), Error);
  auto write = [&](const std::string& text) {
    const auto f = dir.path / "sample.json";
    std::ofstream(f) << text;
    return f.string();
  };
  ps = test::problems_of([&] { load_calibration_sample(write("{\"robots\": [{\"seed\": 0, \"overrides\": {}}]}")); });
  ASSERT_FALSE(ps.empty());
  EXPECT_EQ(ps[0].key, "robots[0].seed");
  ps = test::problems_of([&] {
    load_calibration_sample(write("{\"robots\": [{\"seed\": 2, \"overrides\": {\"controller.gains.k1\": \"[1, 1]\"}}]}"));
  });
  ASSERT_FALSE(ps.empty());
  EXPECT_EQ(ps[0].key, "robots[0].overrides.controller.gains.k1");
  ps = test::problems_of([&] { load_calibration_sample(write("[1, 2]")); });
  ASSERT_FALSE(ps.empty());
  EXPECT_EQ(ps[0].key, "robots");
  // A value out of its range is the loader's message, naming the file.
  try {
    load_calibration_sample(write("{\"robots\": [{\"seed\": 2, \"overrides\": {\"truth.mass_scale\": \"-1\"}}]}"));
    ADD_FAILURE() << "a negative mass scale was accepted";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("mass_scale"), std::string::npos) << e.what();
  }
  // reproduce refuses a model override of the controller, and a number of seeds out of range.
  ReproduceOptions r;
  r.out_dir = (dir.path / "r").string();
  r.model_overrides = {{"controller.gains.k1", "[1, 1]"}};
  EXPECT_THROW(validate(r), Error);
  r.model_overrides.clear();
  EXPECT_NO_THROW(validate(r));
  r.uncertainty_dir = dir.path.string();
  r.uncertainty_seeds = 0;
  EXPECT_THROW(validate(r), Error);
  r.uncertainty_seeds = 101;
  EXPECT_THROW(validate(r), Error);
}

}  // namespace
}  // namespace softankle::experiment

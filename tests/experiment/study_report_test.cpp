// A study's report and the robustness preset (docs/studies.md): Sobol samples with their net property, the
// statistics the pages print (order statistics, rank correlation), the report's table against results.csv, and
// Table 7's figures of a robustness study recomputed from its rows.
#include "softankle/experiment/study_report.hpp"

#include <fmt/format.h>
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <sstream>
#include <string>

#include "softankle/config/study.hpp"
#include "softankle/config/loader.hpp"
#include "softankle/experiment/reproduce.hpp"
#include "softankle/experiment/robustness.hpp"
#include "support/problems.hpp"
#include "support/files.hpp"
#include "support/temp_dir.hpp"

namespace softankle::experiment {
namespace {

namespace fs = std::filesystem;
using test::TempDir;

constexpr auto* write = &test::write_text;

constexpr auto* read = &test::read_text;

bool is_png(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  char magic[8] = {};
  in.read(magic, 8);
  return in.gcount() == 8 && std::string(magic + 1, 3) == "PNG";
}

TEST(StudySample, SobolsFirstSixteenPointsAreANetAndTheSeedIsWhereTheSequenceStarts) {
  TempDir d;
  const auto text = [](int seed) {
    return fmt::format("name: sobol\nscenarios: [step]\ncontrollers: [bs-smc]\nseeds: [1]\n"
                       "sample:\n  method: sobol\n  count: 16\n  seed: {}\n  parameters:\n"
                       "    - {{key: truth.mass_scale, from: 1.0, to: 2.0}}\n"
                       "    - {{key: truth.muscle_force_scale, from: 0.0, to: 1.0}}\n",
                       seed);
  };
  const auto at = [&](int seed) { return expand_study(config::load_study(write(d.path / "s.yaml", text(seed)))); };
  const auto a = at(0);
  ASSERT_EQ(a.size(), 16u);
  // From point 0, the first 2^4 points of a 2-D Sobol sequence are a (0, 4, 2)-net: every elementary box of area
  // 1/16 (16 x 1, 8 x 2, 4 x 4, 2 x 8, 1 x 16) holds exactly one point.
  std::vector<std::pair<double, double>> u;
  for (const auto& t : a) u.emplace_back(std::stod(t.overrides[0].value) - 1.0, std::stod(t.overrides[1].value));
  EXPECT_EQ(u[0].first, 0.0);
  EXPECT_EQ(u[0].second, 0.0);
  for (int bx : {1, 2, 4, 8, 16}) {
    const int by = 16 / bx;
    std::set<std::pair<int, int>> boxes;
    for (const auto& [x, y] : u) {
      ASSERT_GE(x, 0.0);
      ASSERT_LT(x, 1.0);
      ASSERT_GE(y, 0.0);
      ASSERT_LT(y, 1.0);
      boxes.insert({static_cast<int>(x * bx), static_cast<int>(y * by)});
    }
    EXPECT_EQ(boxes.size(), 16u) << bx << " x " << by << " boxes";
  }
  // seed s starts at point s: seed 1's first point is seed 0's second; the same seed gives the same points
  const auto b = at(1);
  EXPECT_EQ(b[0].overrides[0].value, a[1].overrides[0].value);
  EXPECT_EQ(b[0].overrides[1].value, a[1].overrides[1].value);
  EXPECT_EQ(at(1)[7].overrides[1].value, b[7].overrides[1].value);
}

TEST(StudyStatistics, OrderStatisticsRankCorrelationAndParameterNumbers) {
  std::vector<double> v;
  for (int i = 21; i >= 1; --i) v.push_back(i);
  v.push_back(std::nan(""));
  const Distribution d = distribution(v);
  EXPECT_EQ(d.n, 21u);
  EXPECT_DOUBLE_EQ(d.median, 11.0);
  EXPECT_DOUBLE_EQ(d.p05, 2.0);   // 0.05 x 20 = 1: the second smallest
  EXPECT_DOUBLE_EQ(d.p95, 20.0);
  EXPECT_DOUBLE_EQ(d.min, 1.0);
  EXPECT_DOUBLE_EQ(d.max, 21.0);
  EXPECT_DOUBLE_EQ(d.mean, 11.0);
  EXPECT_DOUBLE_EQ(distribution({1.0, 2.0}).median, 1.5);
  EXPECT_EQ(distribution({}).n, 0u);

  const std::vector<double> x{1, 2, 3, 4, 5, 6};
  EXPECT_DOUBLE_EQ(rank_correlation(x, {1, 8, 27, 64, 125, 216}), 1.0);   // monotone, not linear
  EXPECT_DOUBLE_EQ(rank_correlation(x, {6, 5, 4, 3, 2, 1}), -1.0);
  EXPECT_TRUE(std::isnan(rank_correlation(x, {2, 2, 2, 2, 2, 2})));
  EXPECT_TRUE(std::isnan(rank_correlation({1, 2}, {1, 2})));
  // ties get their mean rank: x ranks 0.5 0.5 2 3, y ranks 0 1 2 3
  EXPECT_NEAR(rank_correlation({1, 1, 2, 3}, {1, 2, 3, 4}), 0.9486832980505138, 1e-12);

  EXPECT_EQ(parameter_number("1.25"), 1.25);
  EXPECT_EQ(parameter_number("[6, 6]"), 6.0);
  EXPECT_EQ(parameter_number(" [ 0.5 ,0.5 ] "), 0.5);
  EXPECT_FALSE(parameter_number("[1, 2]").has_value());
  EXPECT_FALSE(parameter_number("sign").has_value());
  EXPECT_FALSE(parameter_number("").has_value());
}

// 2 controllers x 3 k1 x 2 seeds = 12 short step runs.
const char* kGrid =
    "name: grid\ndescription: a small grid\nscenarios: [step]\ncontrollers: [bs-smc, abs-smc]\n"
    "grid:\n  - key: controller.gains.k1\n    values: [[4, 4], [6, 6], [9, 9]]\n  - key: scenario.duration_s\n"
    "    values: [11]\nseeds: [1, 2]\nmetrics: [angle_rmsd_deg]\n";

TEST(StudyReport, ItsTableIsTheResultsAndItDrawsEachMetricAgainstEachParameter) {
  TempDir d;
  const auto spec = config::load_study(write(d.path / "grid.yaml", kGrid));
  StudyOptions o;
  o.out_dir = (d.path / "out").string();
  o.range = std::make_pair(std::size_t{0}, std::size_t{9});
  run_study(spec, o);
  const auto part = write_study_report(o.out_dir);
  EXPECT_EQ(part.rows, 9u);
  EXPECT_NE(read(part.page).find("**Incomplete:** 3 of the 12 tasks"), std::string::npos);
  o.range.reset();
  run_study(spec, o);
  const auto r = write_study_report(o.out_dir);
  EXPECT_EQ(r.rows, 12u);
  EXPECT_TRUE(r.warnings.empty()) << r.warnings.front();
  // two metric columns x two numeric parameters (k1 and the duration); no histograms on a grid
  ASSERT_EQ(r.figures.size(), 4u);
  for (const auto& f : r.figures) EXPECT_TRUE(is_png(fs::path(o.out_dir) / "report" / f)) << f;
  const std::string page = read(r.page);
  EXPECT_EQ(page.find("Incomplete"), std::string::npos);
  // the median of BS-SMC's angle_rmsd_deg[0], recomputed from results.csv
  std::istringstream csv(read(fs::path(o.out_dir) / "results.csv"));
  std::string line;
  std::getline(csv, line);
  ASSERT_EQ(line.substr(line.rfind(',') + 1), "angle_rmsd_deg[1]");
  std::vector<double> bs0;
  std::vector<double> k1, rmsd;
  while (std::getline(csv, line)) {
    std::vector<std::string> cells;
    std::string cell;
    bool quoted = false;
    for (char c : line) {
      if (c == '"') quoted = !quoted;
      else if (c == ',' && !quoted) cells.push_back(std::exchange(cell, ""));
      else cell.push_back(c);
    }
    cells.push_back(cell);
    if (cells[2] == "bs-smc") {
      bs0.push_back(std::stod(cells[cells.size() - 2]));
      k1.push_back(*parameter_number(cells[4]));
      rmsd.push_back(bs0.back());
    }
  }
  ASSERT_EQ(bs0.size(), 6u);
  const Distribution dist = distribution(bs0);
  EXPECT_NE(page.find(fmt::format("| `angle_rmsd_deg[0]` | {:.4g} [{:.4g}, {:.4g}], worst {:.4g} |", dist.median,
                                  dist.p05, dist.p95, dist.max)),
            std::string::npos)
      << page;
  EXPECT_NE(page.find(fmt::format("| `angle_rmsd_deg[0]` | bs-smc | {:+.2f} |", rank_correlation(k1, rmsd))),
            std::string::npos)
      << page;
}

TEST(StudyReport, ASampledStudyGetsHistogramsAndAFolderWithoutAStudyIsRefused) {
  TempDir d;
  const auto spec = config::load_study(write(
      d.path / "lhs.yaml",
      "name: lhs\nscenarios: [step]\ncontrollers: [bs-smc]\ngrid:\n  - key: scenario.duration_s\n    values: [11]\n"
      "sample:\n  method: latin-hypercube\n  count: 6\n  seed: 5\n  parameters:\n"
      "    - {key: truth.mass_scale, from: 1.0, to: 1.3}\nseeds: [1]\nmetrics: [angle_me_deg]\n"));
  StudyOptions o;
  o.out_dir = (d.path / "out").string();
  run_study(spec, o);
  const auto r = write_study_report(o.out_dir);
  std::set<std::string> figs(r.figures.begin(), r.figures.end());
  EXPECT_TRUE(figs.count("figures/hist-angle_me_deg0.png")) << fmt::format("{}", fmt::join(r.figures, " "));
  EXPECT_TRUE(figs.count("figures/angle_me_deg1-vs-truth.mass_scale.png"));
  const auto ps = test::problems_of([&] { write_study_report((d.path / "nothing").string()); });
  ASSERT_EQ(ps.size(), 1u);
  EXPECT_NE(ps[0].message().find("no study.db"), std::string::npos) << ps[0].message();
}

// Two scenarios, one without and one with a subject, short; two sampled robots, two seeds: four cases.
const char* kRobust =
    "name: small-robustness\nscenarios: [sine-no-subject, sine-subject-2]\ncontrollers: [abs-smc]\n"
    "grid:\n  - key: scenario.duration_s\n    values: [12]\n"
    "sample:\n  method: sobol\n  count: 2\n  parameters:\n"
    "    - {key: truth.mass_scale, from: 1.0, to: 1.3}\n"
    "    - {key: subjects.impedance_ranges.dp_stiffness_max_nm_per_rad, from: 40, to: 80}\n"
    "seeds: [1, 2]\n";

TEST(Robustness, TableSevensFiguresAreTheWorstOfTheRowsAsPercentOfTheRange) {
  TempDir d;
  const auto spec = config::load_study(write(d.path / "r.yaml", kRobust));
  StudyOptions o;
  o.out_dir = (d.path / "out").string();
  const auto ran = run_study(spec, o);
  ASSERT_EQ(ran.failed, 0u);
  const StudyTable table = read_study_table(o.out_dir);
  const RobustnessResult r = robustness_of(table);
  ASSERT_EQ(r.controllers.size(), 1u);
  const auto& c = r.controllers[0];
  ASSERT_EQ(c.cases.size(), 4u);
  EXPECT_EQ(c.runs, 8u);
  // each case's figures from its two rows: task i without a subject, task i + 4 with one (the scenario outermost)
  for (std::size_t i = 0; i < 4; ++i) {
    const auto& none = table.rows[i].metrics;
    const auto& with = table.rows[i + 4].metrics;
    ASSERT_EQ(table.tasks[i + 4].overrides[1].value, table.tasks[i].overrides[1].value);
    const auto pct = [](const std::map<std::string, double>& m, const char* what, int j) {
      return 100.0 * m.at(fmt::format("angle_{}_deg[{}]", what, j)) / m.at(fmt::format("desired_range_deg[{}]", j));
    };
    const RobustnessCase& k = c.cases[i];
    EXPECT_EQ(k.seed, table.tasks[i].seed);
    EXPECT_DOUBLE_EQ(k.figures[0], std::max(pct(none, "me", 0), pct(none, "me", 1)));
    EXPECT_DOUBLE_EQ(k.figures[1], std::max(pct(none, "ae", 0), pct(none, "ae", 1)));
    EXPECT_DOUBLE_EQ(k.figures[2], std::max(none.at("angle_rmsd_deg[0]"), none.at("angle_rmsd_deg[1]")));
    EXPECT_DOUBLE_EQ(k.figures[3], std::max(pct(with, "me", 0), pct(with, "me", 1)));
    EXPECT_DOUBLE_EQ(k.figures[5], std::max(with.at("angle_rmsd_deg[0]"), with.at("angle_rmsd_deg[1]")));
    EXPECT_DOUBLE_EQ(none.at("angle_me_pct[1]"), pct(none, "me", 1));
  }
  // the worst case is the case of the largest value
  for (std::size_t f = 0; f < 6; ++f) {
    for (const auto& k : c.cases) EXPECT_LE(k.figures[f], c.cases[c.figures[f].worst].figures[f]);
    EXPECT_DOUBLE_EQ(c.figures[f].distribution.max, c.cases[c.figures[f].worst].figures[f]);
  }
  // A run the supervisor stopped gives its half of the case no figures (not those of a run cut short), and the
  // stop is counted with its rule.
  StudyTable stopped = table;
  stopped.rows[4].completed = false;  // case 0, with a subject
  stopped.rows[4].supervisor_rule = "velocity-limit";
  const RobustnessResult rs = robustness_of(stopped);
  const auto& cs = rs.controllers[0];
  EXPECT_EQ(cs.stopped, c.stopped + 1);
  EXPECT_EQ(cs.unevaluated, c.unevaluated + 1);
  EXPECT_EQ(cs.stop_rules.at("velocity-limit"), 1u);
  EXPECT_DOUBLE_EQ(cs.cases[0].figures[0], c.cases[0].figures[0]);  // its half without a subject is as it was
  for (std::size_t f = 3; f < 6; ++f) EXPECT_TRUE(std::isnan(cs.cases[0].figures[f])) << f;
  for (std::size_t f = 0; f < 6; ++f) EXPECT_DOUBLE_EQ(cs.cases[1].figures[f], c.cases[1].figures[f]);
  const auto files = write_robustness(r, o.out_dir);
  EXPECT_TRUE(is_png(fs::path(o.out_dir) / "figures" / "robustness.png"));
  const std::string page = read(files.page);
  EXPECT_NE(page.find(c.unevaluated == 0 ? "| ABS-SMC | 4 |" : "| ABS-SMC | 4 ("), std::string::npos) << page;
  EXPECT_NE(page.find("[9] (published)"), std::string::npos);
  EXPECT_NE(read(files.json).find("\"with_subject_rmsd_deg\""), std::string::npos);
}

TEST(Robustness, AStudyWithoutTheRangesIsRefusedAndTheShippedPresetLoads) {
  TempDir d;
  const auto spec = config::load_study(write(
      d.path / "m.yaml", "name: m\nscenarios: [step]\ncontrollers: [bs-smc]\ngrid:\n  - key: scenario.duration_s\n"
                         "    values: [11]\nseeds: [1]\nmetrics: [angle_me_deg, angle_ae_deg, angle_rmsd_deg]\n"));
  StudyOptions o;
  o.out_dir = (d.path / "out").string();
  run_study(spec, o);
  const auto ps = test::problems_of([&] { robustness_of(read_study_table(o.out_dir)); });
  ASSERT_EQ(ps.size(), 1u);
  EXPECT_EQ(ps[0].key, "metrics");
  EXPECT_NE(ps[0].message().find("desired_range_deg"), std::string::npos);
  const auto shipped = config::load_study(config::default_study_dir() + "/robustness.yaml");
  EXPECT_EQ(shipped.task_count(), 384u);
  const auto tasks = expand_study(shipped);
  // every sampled key is one the loaders take: the first and the last task run with their overrides
  for (const std::size_t i : {std::size_t{0}, tasks.size() - 1}) {
    StudyTask t = tasks[i];
    t.overrides.push_back({"scenario.duration_s", "4"});
    const StudyTaskResult res = run_study_task(t);
    EXPECT_EQ(res.status, "done") << res.error;
  }
}

// The sweep of `softankle sweep` is the shipped frequency-sweep study: the same runs, the same figures bit for bit
// (ME %, amplitude ratio and phase lag per axis), and the study's keys that vary together make one task each.
TEST(FrequencySweep, TheSweepIsTheShippedStudysTasks) {
  TempDir d;
  const auto spec = config::load_study(config::default_study_dir() + "/frequency-sweep.yaml");
  ASSERT_EQ(spec.task_count(), 12u);  // 2 controllers x 6 (frequency, duration) pairs, not 36
  const auto tasks = expand_study(spec);
  EXPECT_EQ(tasks[1].overrides[0].value, "0.1");
  EXPECT_EQ(tasks[1].overrides[1].value, "42");
  EXPECT_EQ(tasks[3].overrides[1].value, "15.333333333333334");
  StudyOptions so;
  so.out_dir = (d.path / "study").string();
  so.range = std::make_pair(std::size_t{0}, std::size_t{4});  // BS-SMC at 0.05 to 0.3 Hz (the longest runs)
  run_study(spec, so);
  const StudyTable table = read_study_table(so.out_dir);
  ASSERT_EQ(table.rows.size(), 4u);

  ReproduceOptions o;
  o.controllers = {"bs-smc"};
  o.sweep_frequencies_hz = {0.05, 0.1, 0.2, 0.3};
  const SweepResult sw = sweep_frequency(o, config::default_controller_maker());
  ASSERT_EQ(sw.points.size(), 4u);
  for (std::size_t i = 0; i < 4; ++i) {
    const auto& pt = sw.points[i];
    const auto& m = table.rows[i].metrics;
    ASSERT_TRUE(pt.ok) << pt.error;
    EXPECT_EQ(pt.frequency_hz, std::stod(tasks[i].overrides[0].value));
    for (std::size_t j = 0; j < 2; ++j) {
      EXPECT_EQ(pt.amplitude_ratio[j], m.at(fmt::format("amplitude_ratio[{}]", j))) << i;
      EXPECT_EQ(pt.phase_lag_deg[j], m.at(fmt::format("phase_lag_deg[{}]", j))) << i;
      EXPECT_EQ(pt.tracking.angle_rmsd_deg[j], m.at(fmt::format("angle_rmsd_deg[{}]", j))) << i;
    }
    EXPECT_EQ(pt.percent.me_pct, std::max(m.at("angle_me_pct[0]"), m.at("angle_me_pct[1]"))) << i;
    // physics: below the breakdown the platform follows the sine, with a lag that grows with the frequency
    EXPECT_GT(pt.amplitude_ratio[0], 0.8);
    EXPECT_LT(pt.amplitude_ratio[0], 1.2);
    if (i > 0) {
      EXPECT_GT(pt.phase_lag_deg[0], sw.points[i - 1].phase_lag_deg[0]) << i;
    }
  }
}

TEST(FrequencySweep, AKeysAxisNeedsOneValuePerKey) {
  TempDir d;
  const auto ps = test::problems_of([&] {
    config::load_study(write(d.path / "bad.yaml",
                             "name: bad\nscenarios: [sine-no-subject]\ncontrollers: [bs-smc]\nseeds: [1]\n"
                             "grid:\n  - keys: [scenario.trajectory.frequency_hz, scenario.duration_s]\n"
                             "    values: [[0.1, 42], [0.2]]\n"));
  });
  ASSERT_FALSE(ps.empty());
  EXPECT_EQ(ps[0].key, "grid[0].values[1]");
}

}  // namespace
}  // namespace softankle::experiment

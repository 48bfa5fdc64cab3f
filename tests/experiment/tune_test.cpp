// `softankle tune` (docs/tuning.md): the search improves on the shipped gains and on a poor start, never runs gains
// that violate eq. (47), is the same bit for bit twice, writes a controller file that loads and gives the reported
// objective again, scores tasks as documented (the worse axis, penalties), and refuses bad input naming it.
#include "softankle/experiment/tune.hpp"

#include <fmt/format.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>

#include "softankle/config/loader.hpp"
#include "softankle/config/study.hpp"
#include "softankle/core/error.hpp"
#include "support/problems.hpp"
#include "support/files.hpp"
#include "support/temp_dir.hpp"

namespace softankle::experiment {
namespace {

namespace fs = std::filesystem;
using test::problems_of;
using test::TempDir;

constexpr auto* read = &test::read_text;

// Two tasks of 6 s (the sine without subject, 4 s evaluated) on two robots of a Latin hypercube: an evaluation is
// two short runs, so that a search of a dozen evaluations stays well under a second.
config::StudySpec tiny_study(const TempDir& d, const std::string& controllers = "[bs-smc]") {
  const fs::path p = d.path / "tiny.yaml";
  std::ofstream(p) << "name: tiny\nscenarios: [sine-no-subject]\ncontrollers: " << controllers
                   << "\ngrid:\n  - key: scenario.duration_s\n    values: [6]\n"
                      "sample:\n  method: latin-hypercube\n  count: 2\n  seed: 3\n  parameters:\n"
                      "    - {key: truth.mass_scale, from: 1.0, to: 1.3}\nseeds: [1]\n";
  return config::load_study(p.string());
}

TuneOptions small_options(int evaluations) {
  TuneOptions o;
  o.controller = "bs-smc";
  o.objective = "angle_rmsd_deg";
  o.evaluations = evaluations;
  o.held_out_seeds = {};
  o.jobs = 2;
  return o;
}

TEST(Tune, ImprovesOnTheShippedGainsOnTheTrainingTasks) {
  TempDir d;
  const auto spec = tiny_study(d);
  const TuneResult r = tune_controller(spec, small_options(20));
  ASSERT_EQ(r.training_tasks.size(), 2u);
  EXPECT_EQ(r.history.front().phase, "calibrated");
  EXPECT_LT(r.tuned_training.objective, r.calibrated_training.objective);
  EXPECT_EQ(r.tuned_training.stopped + r.tuned_training.failed, 0u);
  // the reported best is the smallest objective of the search
  double best = INFINITY;
  for (const auto& e : r.history) {
    if (e.index > 0 && e.feasible) best = std::min(best, e.objective);
  }
  EXPECT_EQ(best, r.tuned_training.objective);
  ASSERT_EQ(r.phases.size(), 2u);
  EXPECT_EQ(r.phases[0].algorithm, "GN_ISRES");
  EXPECT_EQ(r.phases[1].algorithm, "LN_COBYLA");
  EXPECT_EQ(r.phases[0].budget + r.phases[1].budget, 20);
  EXPECT_LE(r.phases[1].best, r.phases[0].best);
}

TEST(Tune, NeverRunsGainsThatViolateEq47AndImprovesOnAPoorStart) {
  TempDir d;
  const auto spec = tiny_study(d);
  TuneOptions o = small_options(14);
  // Bounds reaching far into det B = h (c1 + k1) - 1/4 <= 0, and a start near its edge: soft, slow gains.
  o.bounds = {{"c1", {0.01, 20.0}}, {"k1", {0.01, 20.0}}, {"h", {0.05, 300.0}}};
  o.start = std::vector<double>{0.2, 0.2, 1.0, 0.5};
  const TuneResult r = tune_controller(spec, o);
  std::size_t refused = 0, ran = 0;
  for (const auto& e : r.history) {
    const double c1 = e.values[0], k1 = e.values[1], h = e.values[2];
    const bool eq47 = c1 > 0.0 && k1 > 0.0 && h > 0.0 && h * (c1 + k1) - 0.25 > 0.0;
    EXPECT_EQ(e.feasible, eq47) << e.index;
    if (e.ran) {
      ++ran;
      EXPECT_TRUE(eq47) << "evaluation " << e.index << " ran c1 " << c1 << " k1 " << k1 << " h " << h;
    }
    if (!e.feasible) {
      ++refused;
      EXPECT_FALSE(e.ran);
      EXPECT_EQ(e.objective, 10.0 * o.penalty);
    }
  }
  EXPECT_GT(refused, 0u) << "the bounds were meant to make the search propose infeasible gains";
  EXPECT_GT(ran, 2u);
  // evaluation 1 is the start
  EXPECT_NEAR(r.history[1].values[2], 1.0, 1e-12);
  EXPECT_LT(r.tuned_training.objective, r.history[1].objective);
  for (const auto& c : r.tuned_conditions) EXPECT_TRUE(c.holds) << c.name;
}

TEST(Tune, IsTheSameBitForBitTwiceOnAnyNumberOfThreads) {
  TempDir d;
  const auto spec = tiny_study(d);
  TuneOptions a = small_options(9);
  a.jobs = 1;
  TuneOptions b = a;
  b.jobs = 2;
  const TuneResult ra = tune_controller(spec, a), rb = tune_controller(spec, b);
  EXPECT_EQ(render_tune_history_csv(ra), render_tune_history_csv(rb));
  ASSERT_EQ(ra.history.size(), rb.history.size());
  for (std::size_t i = 0; i < ra.history.size(); ++i) {
    EXPECT_EQ(ra.history[i].values, rb.history[i].values) << i;
    EXPECT_EQ(ra.history[i].objective, rb.history[i].objective) << i;
  }
  // another NLopt seed is another global search
  TuneOptions c = a;
  c.nlopt_seed = 2;
  EXPECT_NE(render_tune_history_csv(tune_controller(spec, c)), render_tune_history_csv(ra));
}

TEST(Tune, WritesAControllerFileThatLoadsAndGivesTheReportedObjective) {
  TempDir d;
  const auto spec = tiny_study(d);
  TuneOptions o = small_options(6);
  o.held_out_seeds = {101};
  o.out_dir = (d.path / "out").string();
  const TuneResult r = tune_controller(spec, o);
  for (const char* f : {"gains.yaml", "tune.md", "tune.json", "history.csv"}) {
    EXPECT_TRUE(fs::exists(d.path / "out" / f)) << f;
  }
  const control::ControllerConfig cfg = config::load_controller_config((d.path / "out" / "gains.yaml").string());
  EXPECT_EQ(cfg.kind, "bs-smc");
  for (int i = 0; i < 2; ++i) {
    EXPECT_EQ(cfg.smc.gains.c1[i], r.tuned[0]);
    EXPECT_EQ(cfg.smc.gains.k1[i], r.tuned[1]);
    EXPECT_EQ(cfg.smc.gains.h[i], r.tuned[2]);
    EXPECT_EQ(cfg.smc.gains.beta[i], r.tuned[3]);
  }
  // everything else is the shipped file's
  const auto shipped = config::load_named_controller_config("bs-smc");
  EXPECT_EQ(cfg.smc.velocity.cutoff_hz, shipped.smc.velocity.cutoff_hz);
  EXPECT_EQ(cfg.smc.allocation.pretension_n, shipped.smc.allocation.pretension_n);
  const TuneScore again = score_tasks(r.training_tasks, tune_overrides_of(r.parameters, cfg), o);
  EXPECT_EQ(again.objective, r.tuned_training.objective);

  const auto j = nlohmann::json::parse(read(d.path / "out" / "tune.json"));
  EXPECT_EQ(j["training"]["tuned"]["objective"].get<double>(), r.tuned_training.objective);
  EXPECT_EQ(j["training"]["calibrated"]["objective"].get<double>(), r.calibrated_training.objective);
  ASSERT_TRUE(r.tuned_held_out && r.calibrated_held_out);
  EXPECT_EQ(r.tuned_held_out->tasks, r.training_tasks.size());
  EXPECT_EQ(j["held_out"]["tuned"]["objective"].get<double>(), r.tuned_held_out->objective);
  EXPECT_EQ(j["held_out"]["seeds"], nlohmann::json::array({101}));
  // the held-out tasks are the training tasks with the other seed
  const auto held = tune_tasks(spec, "bs-smc", std::vector<std::uint64_t>{101});
  EXPECT_EQ(score_tasks(held, r.tuned_overrides, o).objective, r.tuned_held_out->objective);

  std::istringstream csv(read(d.path / "out" / "history.csv"));
  std::string line;
  std::getline(csv, line);
  EXPECT_EQ(line, "index,phase,c1,k1,h,beta,objective,feasible,ran,stopped,failed");
  std::size_t rows = 0;
  while (std::getline(csv, line)) ++rows;
  EXPECT_EQ(rows, r.history.size());
  const std::string md = read(d.path / "out" / "tune.md");
  EXPECT_NE(md.find("det B[theta]"), std::string::npos);
  EXPECT_NE(md.find("Held out"), std::string::npos);

  // a second tune into the same folder needs overwrite
  const auto ps = problems_of([&] { tune_controller(spec, o); });
  ASSERT_EQ(ps.size(), 1u);
  EXPECT_EQ(ps[0].file, o.out_dir);
}

TEST(Tune, ScoresTheWorseAxisTheStatisticAndPenalties) {
  TempDir d;
  const auto spec = tiny_study(d);
  std::vector<StudyTask> tasks = tune_tasks(spec, "bs-smc");
  ASSERT_EQ(tasks.size(), 2u);
  // a third task that cannot run: a truth value out of range
  StudyTask bad = tasks[0];
  bad.overrides.push_back({"truth.mass_scale", "-5"});
  tasks.push_back(bad);
  TuneOptions o = small_options(1);
  o.statistic = "max";
  const TuneScore s = score_tasks(tasks, {}, o);
  ASSERT_EQ(s.values.size(), 3u);
  EXPECT_EQ(s.failed, 1u);
  EXPECT_EQ(s.values[2], o.penalty);
  EXPECT_EQ(s.objective, o.penalty);
  for (std::size_t i = 0; i < 2; ++i) {
    const StudyTaskResult t = run_study_task(tasks[i]);
    ASSERT_TRUE(t.completed);
    EXPECT_EQ(s.values[i], std::max(t.metric("angle_rmsd_deg[0]"), t.metric("angle_rmsd_deg[1]")));
  }
  o.statistic = "mean";
  EXPECT_EQ(score_tasks(tasks, {}, o).objective, (s.values[0] + s.values[1] + s.values[2]) / 3.0);
  o.statistic = "p90";  // between the 2nd and 3rd of 3 sorted values, at 0.8 of the way
  std::vector<double> v = s.values;
  std::sort(v.begin(), v.end());
  EXPECT_DOUBLE_EQ(score_tasks(tasks, {}, o).objective, v[1] + 0.8 * (v[2] - v[1]));
  o.objective = "angle_rmsd_deg[1]";
  o.statistic = "mean";
  const TuneScore phi = score_tasks({tasks[0]}, {}, o);
  EXPECT_EQ(phi.objective, run_study_task(tasks[0]).metric("angle_rmsd_deg[1]"));
}

TEST(Tune, RefusesBadInputNamingIt) {
  TempDir d;
  const auto spec = tiny_study(d);
  TuneOptions o = small_options(10);
  o.controller = "lqr";
  o.statistic = "median";
  o.objective = "angle_rmsd_deg[2]";
  o.evaluations = 0;
  o.held_out_seeds = {1, 2};
  const auto ps = problems_of([&] { validate(o, spec); });
  ASSERT_EQ(ps.size(), 5u);
  EXPECT_EQ(ps[0].key, "CONTROLLER");
  EXPECT_EQ(ps[0].value, "lqr");
  EXPECT_EQ(ps[1].key, "--objective");
  EXPECT_EQ(ps[1].value, "angle_rmsd_deg[2]");
  EXPECT_EQ(ps[2].key, "--statistic");
  EXPECT_EQ(ps[2].value, "median");
  EXPECT_EQ(ps[2].expected, "mean, max or p90 (over the tasks)");
  EXPECT_EQ(ps[3].key, "--evaluations");
  EXPECT_EQ(ps[4].key, "--held-out-seeds");
  EXPECT_EQ(ps[4].value, "1:3");
  EXPECT_EQ(ps[4].expected, "seeds that are not the study's training seeds (1)");

  TuneOptions b = small_options(10);
  b.controller = "abs-smc";
  b.bounds = {{"beta", {1.0, 2.0}}, {"h", {5.0, 1.0}}};
  const auto pb = problems_of([&] { validate(b, spec); });
  ASSERT_EQ(pb.size(), 3u);
  EXPECT_EQ(pb[0].file, spec.file);
  EXPECT_EQ(pb[0].key, "controllers");
  EXPECT_EQ(pb[0].value, "[bs-smc]");
  EXPECT_EQ(pb[1].key, "--bound");
  EXPECT_EQ(pb[1].value, "beta=1:2");
  EXPECT_EQ(pb[1].expected, "NAME=LO:HI with NAME one of c1, k1, h, xi2_scale");
  EXPECT_EQ(pb[2].value, "h=5:1");

  for (const char* text : {"101", "5:5", "a:b", "0:20000", ":3"}) {
    const auto pr = problems_of([&] { parse_seed_range(text); });
    ASSERT_EQ(pr.size(), 1u) << text;
    EXPECT_EQ(pr[0].key, "--held-out-seeds");
    EXPECT_EQ(pr[0].value, text);
  }
  EXPECT_EQ(parse_seed_range("101:104"), (std::vector<std::uint64_t>{101, 102, 103}));
  EXPECT_EQ(parse_tune_metric("actuator_rmsd_mm[2]").width, 3u);
  EXPECT_EQ(problems_of([&] { parse_tune_metric("samples"); }).at(0).key, "--objective");

  // a study whose grid sets a tuned gain
  const fs::path p = d.path / "gains.yaml";
  std::ofstream(p) << "name: g\nscenarios: [sine-no-subject]\ncontrollers: [bs-smc]\n"
                      "grid:\n  - key: controller.gains.h\n    values: [[60, 60]]\nseeds: [1]\n";
  const auto pg = problems_of([&] { validate(small_options(10), config::load_study(p.string())); });
  ASSERT_EQ(pg.size(), 1u);
  EXPECT_EQ(pg[0].key, "grid[0].key");
  EXPECT_EQ(pg[0].value, "controller.gains.h");
}

TEST(Tune, TunesTheObserverOfAbsSmcNotItsUnusedBeta) {
  const auto params = tune_parameters("abs-smc");
  ASSERT_EQ(params.size(), 4u);
  EXPECT_EQ(params[3].name, "xi2_scale");
  const auto shipped = config::load_named_controller_config("abs-smc");
  const auto o = tune_overrides(params, {5.0, 7.0, 100.0, 2.0}, shipped);
  ASSERT_EQ(o.size(), 4u);
  EXPECT_EQ(o[0].key, "controller.gains.c1");
  EXPECT_EQ(o[0].value, "[5, 5]");
  EXPECT_EQ(o[3].key, "controller.observer.xi2");
  EXPECT_EQ(o[3].value, fmt::format("[{}, {}]", 2.0 * shipped.smc.observer.xi2[0], 2.0 * shipped.smc.observer.xi2[1]));
  // the written file reads back to these gains
  const std::string text = tuned_controller_yaml("abs-smc", o, "# test\n");
  const auto cfg = config::load_controller_config_text(text, "tuned.yaml");
  EXPECT_EQ(cfg.smc.gains.h[1], 100.0);
  EXPECT_EQ(cfg.smc.observer.xi2[1], 2.0 * shipped.smc.observer.xi2[1]);
  EXPECT_EQ(cfg.smc.gains.beta, shipped.smc.gains.beta);
  EXPECT_EQ(cfg.smc.adaptive.gamma, shipped.smc.adaptive.gamma);
}

}  // namespace
}  // namespace softankle::experiment

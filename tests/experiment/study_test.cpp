// Studies (docs/studies.md): the file's validation, the tasks' expansion (grid, Latin hypercube), and runs that give
// the same table whatever the number of threads and however often the study was stopped and resumed; a task that
// fails is recorded with its error; a folder of another study is refused.
#include "softankle/experiment/study.hpp"

#include <fmt/format.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <functional>
#include <cmath>
#include <set>
#include <sstream>
#include <string>

#include "softankle/config/loader.hpp"
#include "softankle/config/study.hpp"
#include "softankle/config/uncertainty.hpp"
#include "softankle/core/error.hpp"
#include "support/problems.hpp"
#include "softankle/experiment/simulate.hpp"
#include "support/files.hpp"
#include "support/temp_dir.hpp"

namespace softankle::experiment {
namespace {

namespace fs = std::filesystem;

using test::TempDir;

constexpr auto* write = &test::write_text;

constexpr auto* read = &test::read_text;

using test::problems_of;

// 2 controllers x 2 k1 x 2 seeds = 8 short tasks (the step, 11 s).
const char* kSmall =
    "name: small\nscenarios: [step]\ncontrollers: [bs-smc, abs-smc]\n"
    "grid:\n  - key: controller.gains.k1\n    values: [[5, 5], [7, 7]]\n  - key: scenario.duration_s\n"
    "    values: [11]\nseeds: [1, 2]\nmetrics: [angle_rmsd_deg, angle_me_deg]\n";

TEST(StudyFile, EveryProblemIsNamed) {
  TempDir d;
  const auto ps = problems_of([&] {
    config::load_study(write(d.path / "bad.yaml",
                             "name: bad\nscenarios: [no-such-scenario]\ncontrollers: [bs-smc, lqr]\n"
                             "grid:\n  - key: trut.mass_scale\n    values: [1]\n  - key: truth.mass_scale\n"
                             "    range: {from: 1, to: 2, count: 1}\nseeds: []\n"
                             "sample:\n  method: halton\n  count: 4\n  parameters:\n"
                             "    - {key: truth.muscle_spread, from: 0.2, to: 0.1}\n"));
  });
  std::set<std::string> keys;
  for (const auto& p : ps) keys.insert(p.key);
  for (const char* k : {"scenarios[0]", "controllers[1]", "grid[0].key", "grid[1].range.count", "seeds",
                        "sample.method", "sample.parameters[0].to"}) {
    EXPECT_TRUE(keys.count(k)) << k << " not among the problems";
  }
}

TEST(StudyFile, TheShippedGridHasItsTasksInIndexOrder) {
  const config::StudySpec s = config::load_study(std::string(SOFTANKLE_SOURCE_DIR) + "/studies/gains-grid.yaml");
  EXPECT_EQ(s.task_count(), 32u);
  const auto tasks = expand_study(s);
  ASSERT_EQ(tasks.size(), 32u);
  for (std::size_t i = 0; i < tasks.size(); ++i) EXPECT_EQ(tasks[i].index, i);
  // controller outermost after the scenario, then k1, then h, seed innermost
  EXPECT_EQ(tasks[0].controller, "bs-smc");
  EXPECT_EQ(tasks[16].controller, "abs-smc");
  EXPECT_EQ(tasks[0].seed, 1u);
  EXPECT_EQ(tasks[1].seed, 2u);
  EXPECT_EQ(tasks[2].overrides[1].value, "[120, 120]");
  EXPECT_EQ(tasks[4].overrides[0].value, "[6, 6]");
  EXPECT_EQ(study_parameter_keys(s), (std::vector<std::string>{"controller.gains.k1", "controller.gains.h"}));
}

TEST(StudyFile, ALatinHypercubePutsOneSampleInEachStratumAndIsFixedByItsSeed) {
  TempDir d;
  const auto file = write(d.path / "lhs.yaml",
                          "name: lhs\nscenarios: [step]\ncontrollers: [bs-smc]\nseeds: [1]\n"
                          "sample:\n  method: latin-hypercube\n  count: 10\n  seed: 3\n  parameters:\n"
                          "    - {key: truth.mass_scale, from: 1.0, to: 2.0}\n"
                          "    - {key: controller.gains.k1, from: 4, to: 8, repeat: 2}\n");
  const auto s = config::load_study(file);
  const auto a = expand_study(s), b = expand_study(s);
  ASSERT_EQ(a.size(), 10u);
  std::set<int> strata;
  for (std::size_t i = 0; i < a.size(); ++i) {
    EXPECT_EQ(a[i].overrides[0].value, b[i].overrides[0].value);
    const double v = std::stod(a[i].overrides[0].value);
    ASSERT_GE(v, 1.0);
    ASSERT_LT(v, 2.0);
    strata.insert(static_cast<int>((v - 1.0) * 10.0));
    EXPECT_EQ(a[i].overrides[1].value.front(), '[');  // repeat 2: [v, v]
  }
  EXPECT_EQ(strata.size(), 10u);
}

// `sample.uncertainty: shipped` draws config/uncertainty.yaml's parameters (the calibration's ranges) before the
// study's own; a log-scale range puts one sample in each of its strata in log(value), and the file's text becomes
// part of the study's definition (a changed range is a changed study).
TEST(StudyFile, TheRobustnessStudyDrawsTheCalibrationsRangesLogScaledWhereTheyAre) {
  const auto s = config::load_study(config::default_study_dir() + "/robustness.yaml");
  const auto ranges = config::load_uncertainty(config::default_uncertainty_file());
  ASSERT_GE(ranges.size(), 8u);
  ASSERT_EQ(s.sampled.size(), ranges.size() + 4);
  EXPECT_EQ(s.uncertainty_file, config::default_uncertainty_file());
  EXPECT_NE(s.text.find("# --- sample.uncertainty: uncertainty.yaml"), std::string::npos);
  std::size_t logs = 0;
  for (std::size_t k = 0; k < ranges.size(); ++k) {
    EXPECT_EQ(s.sampled[k].key, ranges[k].key);
    EXPECT_EQ(s.sampled[k].from, ranges[k].from);
    EXPECT_EQ(s.sampled[k].to, ranges[k].to);
    EXPECT_EQ(s.sampled[k].log_scale, ranges[k].log_scale);
    logs += ranges[k].log_scale ? 1 : 0;
  }
  EXPECT_EQ(s.sampled[ranges.size()].key, "truth.muscle_spread");
  ASSERT_GT(logs, 0u);
  const auto tasks = expand_study(s);
  const std::size_t samples = static_cast<std::size_t>(s.sample_count);
  for (std::size_t k = 0; k < ranges.size(); ++k) {
    const auto& p = ranges[k];
    std::set<int> strata;
    for (std::size_t j = 0; j < samples; ++j) {
      const std::size_t i = j * s.seeds.size();  // the first scenario and controller: sample j, its first seed
      ASSERT_EQ(tasks[i].overrides[k].key, p.key);
      std::string text = tasks[i].overrides[k].value;
      if (p.repeat > 1) {
        ASSERT_EQ(text.front(), '[') << text;
        text = text.substr(1, text.find(',') - 1);
      }
      const double v = std::stod(text);
      ASSERT_GE(v, p.from) << p.key;
      ASSERT_LE(v, p.to) << p.key;
      const double u = p.log_scale ? std::log(v / p.from) / std::log(p.to / p.from) : (v - p.from) / (p.to - p.from);
      strata.insert(std::min(static_cast<int>(u * static_cast<double>(samples)), static_cast<int>(samples) - 1));
    }
    EXPECT_EQ(strata.size(), samples) << p.key << ": one sample per stratum of its scale";
  }
}

TEST(StudyFile, AnUncertaintyFilesProblemsAreNamed) {
  TempDir d;
  const auto bad = write(d.path / "ranges.yaml",
                         "parameters:\n"
                         "  - {key: truth.mass_scale, from: 1.3, to: 1.0, source: x}\n"
                         "  - {key: robot.effects.pulley_mu, from: 0, to: 0.2, scale: log, source: x}\n"
                         "  - {key: robot.effects.pulley_mu, from: 0.1, to: 0.2, scale: cubic, source: x}\n"
                         "  - {key: truth.valve_time_constant_scale, from: 1, to: 2}\n"
                         "  - {key: robt.x, from: 1, to: 2, source: x}\n");
  std::set<std::string> keys;
  for (const auto& p : problems_of([&] { config::load_uncertainty(bad); })) keys.insert(p.key);
  for (const char* k : {"parameters[0].to", "parameters[1].from", "parameters[2].key", "parameters[2].scale",
                        "parameters[3].source", "parameters[4].key"}) {
    EXPECT_TRUE(keys.count(k)) << k << " not among the problems";
  }
  // A study naming it says which of its keys failed, and so does one naming a file that is not there.
  for (const std::string& ranges : {std::string("ranges.yaml"), std::string("missing.yaml")}) {
    const auto study = write(d.path / "s.yaml",
                             "name: s\nscenarios: [step]\ncontrollers: [bs-smc]\nseeds: [1]\n"
                             "sample:\n  method: random\n  count: 2\n  uncertainty: " + ranges + "\n");
    const auto ps = problems_of([&] { config::load_study(study); });
    ASSERT_EQ(ps.size(), 1u) << ranges;
    EXPECT_EQ(ps[0].key, "sample.uncertainty") << ranges;
  }
  // A good file alone is a whole sample: no `parameters` needed.
  const auto good = write(d.path / "good.yaml", "parameters:\n  - {key: truth.mass_scale, from: 1.0, to: 1.3, "
                                                "source: the platform's fixings}\n");
  const auto study = write(d.path / "g.yaml", "name: g\nscenarios: [step]\ncontrollers: [bs-smc]\nseeds: [1]\n"
                                              "sample:\n  method: random\n  count: 3\n  uncertainty: good.yaml\n");
  const auto s = config::load_study(study);
  ASSERT_EQ(s.sampled.size(), 1u);
  EXPECT_EQ(expand_study(s).size(), 3u);
}

// The unit-cube samples behind a study's and the calibration's draws: every coordinate's n strata hold one point
// each, the coordinates are shuffled independently, and the seed fixes them.
TEST(StudyFile, EveryCoordinateOfALatinHypercubeHoldsOnePointPerStratum) {
  const std::size_t n = 37, dims = 5;
  const auto pts = unit_samples("latin-hypercube", n, dims, 7);
  ASSERT_EQ(pts.size(), n);
  for (std::size_t p = 0; p < dims; ++p) {
    std::set<std::size_t> strata;
    for (const auto& x : pts) {
      ASSERT_EQ(x.size(), dims);
      EXPECT_GE(x[p], 0.0);
      EXPECT_LT(x[p], 1.0);
      strata.insert(static_cast<std::size_t>(std::floor(x[p] * static_cast<double>(n))));
    }
    EXPECT_EQ(strata.size(), n) << "coordinate " << p;
  }
  EXPECT_EQ(unit_samples("latin-hypercube", n, dims, 7), pts);
  EXPECT_NE(unit_samples("latin-hypercube", n, dims, 8), pts);
  int same = 0;  // the same stratum in coordinates 0 and 1: about once by chance, n times if not shuffled apart
  for (const auto& x : pts) same += std::floor(x[0] * n) == std::floor(x[1] * n);
  EXPECT_LT(same, 5);
}

TEST(Study, TheTableIsTheSameOnOneOrTwoThreadsAndAfterAResume) {
  TempDir d;
  const auto spec = config::load_study(write(d.path / "small.yaml", kSmall));
  StudyOptions one;
  one.out_dir = (d.path / "one").string();
  one.jobs = 1;
  const auto r1 = run_study(spec, one);
  EXPECT_EQ(r1.ran, 8u);
  EXPECT_EQ(r1.failed, 0u);
  StudyOptions two;
  two.out_dir = (d.path / "two").string();
  two.jobs = 2;
  run_study(spec, two);
  EXPECT_EQ(read(r1.results_csv), read(d.path / "two" / "results.csv"));
  // stopped after three tasks, then resumed: the same table, and a third run runs nothing
  StudyOptions part;
  part.out_dir = (d.path / "part").string();
  part.jobs = 2;
  part.range = std::make_pair(std::size_t{2}, std::size_t{5});
  EXPECT_EQ(run_study(spec, part).ran, 3u);
  part.range.reset();
  const auto rest = run_study(spec, part);
  EXPECT_EQ(rest.ran, 5u);
  EXPECT_EQ(rest.skipped, 3u);
  EXPECT_EQ(read(r1.results_csv), read(d.path / "part" / "results.csv"));
  EXPECT_EQ(run_study(spec, part).ran, 0u);
  // a task's figures are simulate's for the same inputs
  const auto tasks = expand_study(spec);
  SimulateRequest req;
  req.scenario_path = tasks[5].scenario;
  req.controller = tasks[5].controller;
  req.has_seed_override = true;
  req.seed_override = tasks[5].seed;
  req.overrides = tasks[5].overrides;
  req.keep_records = false;
  const auto direct = simulate(req, config::default_controller_maker(req.overrides));
  std::istringstream lines(read(r1.results_csv));
  std::string line;
  for (int i = 0; i <= 6; ++i) std::getline(lines, line);  // the header, then tasks 0..5
  EXPECT_EQ(line.substr(0, 2), "5,");
  EXPECT_NE(line.find(fmt::format(",{},", direct.metrics.angle_rmsd_deg[0])), std::string::npos) << line;
}

TEST(Study, AFailedTaskIsRecordedWithItsErrorAndAnotherStudysFolderIsRefused) {
  TempDir d;
  const auto spec = config::load_study(write(
      d.path / "f.yaml", "name: f\nscenarios: [step]\ncontrollers: [bs-smc]\ngrid:\n  - key: truth.mass_scale\n"
                         "    values: [1.1, -1]\n  - key: scenario.duration_s\n    values: [11]\nseeds: [1]\n"));
  StudyOptions o;
  o.out_dir = (d.path / "out").string();
  o.jobs = 2;
  const auto r = run_study(spec, o);
  EXPECT_EQ(r.failed, 1u);
  const std::string csv = read(r.results_csv);
  EXPECT_NE(csv.find("1,step,bs-smc,1,-1,11,failed,"), std::string::npos) << csv;
  EXPECT_NE(csv.find("expected a number in (0, 10] (set by an override)"), std::string::npos) << csv;
  EXPECT_NE(csv.find("0,step,bs-smc,1,1.1,11,done,,1,ok,none,"), std::string::npos) << csv;
  const auto other = config::load_study(write(d.path / "small.yaml", kSmall));
  const auto ps = problems_of([&] { run_study(other, o); });
  ASSERT_EQ(ps.size(), 1u);
  EXPECT_NE(ps[0].message().find("another study"), std::string::npos) << ps[0].message();
  o.overwrite = true;
  EXPECT_EQ(run_study(other, o).ran, 8u);
  EXPECT_EQ(read(r.results_csv).find("failed"), std::string::npos);
}

// `logs: true`: every task also writes its per-cycle log, and its metrics are those of the run without one.
TEST(Study, LogsOnRequestWithTheSameMetrics) {
  TempDir d;
  const std::string body = "scenarios: [step]\ncontrollers: [bs-smc]\ngrid:\n  - key: scenario.duration_s\n"
                           "    values: [11]\nseeds: [1, 2]\nmetrics: [angle_rmsd_deg]\n";
  const auto with = config::load_study(write(d.path / "with.yaml", "name: with\nlogs: true\n" + body));
  const auto without = config::load_study(write(d.path / "without.yaml", "name: without\n" + body));
  EXPECT_TRUE(with.keep_logs);
  EXPECT_FALSE(without.keep_logs);
  StudyOptions a, b;
  a.out_dir = (d.path / "a").string();
  b.out_dir = (d.path / "b").string();
  run_study(with, a);
  run_study(without, b);
  EXPECT_EQ(read(d.path / "a" / "results.csv"), read(d.path / "b" / "results.csv"));
  EXPECT_FALSE(fs::exists(d.path / "b" / "logs"));
  for (std::size_t i = 0; i < 2; ++i) {
    const fs::path log = fs::path(study_task_log_dir(a.out_dir, i)) / "log.csv";
    ASSERT_TRUE(fs::is_regular_file(log)) << log;
    std::istringstream lines(read(log));
    std::string line;
    std::size_t n = 0;
    while (std::getline(lines, line)) ++n;
    EXPECT_GT(n, 11000u) << log;  // a header and a row per 1-ms cycle of the 11-s run (and its stop)
  }
  EXPECT_EQ(fs::path(study_task_log_dir("D", 7)).filename(), "task-000007");
}

// --range with --stride: every stride-th task of the range, what a Slurm array task runs.
TEST(Study, AStrideRunsEveryNthTaskOfTheRange) {
  TempDir d;
  const auto spec = config::load_study(write(d.path / "small.yaml", kSmall));
  StudyOptions o;
  o.out_dir = (d.path / "out").string();
  o.range = std::make_pair(std::size_t{1}, std::size_t{8});
  o.stride = 3;
  const auto r = run_study(spec, o);
  EXPECT_EQ(r.ran, 3u);  // tasks 1, 4, 7
  std::istringstream lines(read(r.results_csv));
  std::string line;
  std::getline(lines, line);
  std::vector<std::string> first;
  while (std::getline(lines, line)) first.push_back(line.substr(0, line.find(',')));
  EXPECT_EQ(first, (std::vector<std::string>{"1", "4", "7"}));
}

// A stand-in for one of Slurm's commands (the real ones: scripts/slurm-test.sh): a script that prints `out`.
std::string fake_command(const fs::path& path, const std::string& out) {
  write(path, "#!/bin/sh\nprintf '" + out + "'\n");
  fs::permissions(path, fs::perms::owner_all);
  return path.string();
}

// The one range of tasks per array task, for the study's --tasks-per-job and the calibration's two: the option named,
// its value and the range; the ends of the range accepted; a study submission refuses a value out of it before
// writing anything.
TEST(Study, TasksPerArrayTaskOutOfRangeAreNamedByTheirOption) {
  for (const std::size_t k : {std::size_t{1}, kMaxTasksPerArrayTask}) {
    EXPECT_FALSE(tasks_per_array_task_problem(k, "--tasks-per-job").has_value()) << k;
  }
  for (const std::size_t k : {std::size_t{0}, kMaxTasksPerArrayTask + 1}) {
    const auto p = tasks_per_array_task_problem(k, "--robots-per-job");
    ASSERT_TRUE(p.has_value()) << k;
    EXPECT_EQ(p->key, "--robots-per-job");
    EXPECT_EQ(p->value, std::to_string(k));
    EXPECT_EQ(p->expected, "1 to 100000");
  }
  TempDir d;
  const auto spec = config::load_study(write(d.path / "small.yaml", kSmall));
  SlurmOptions so;
  so.out_dir = (d.path / "out").string();
  so.tasks_per_job = 0;
  so.sbatch = fake_command(d.path / "sbatch", "4242");
  try {
    submit_study_slurm(spec, so);
    ADD_FAILURE() << "0 tasks per array task was submitted";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("--tasks-per-job"), std::string::npos) << e.what();
  }
  EXPECT_FALSE(fs::exists(d.path / "out")) << "nothing written";
}

// study collect --wait: the finished tasks are counted in the shards; the wait ends when all are there, when the
// study's job has left the queue, or at the timeout.
TEST(Study, AWaitCountsTheShardsAndEndsWhenAllAreThereOrTheJobHasLeftTheQueue) {
  TempDir d;
  const auto spec = config::load_study(write(d.path / "small.yaml", kSmall));
  const std::string dir = (d.path / "out").string();
  SlurmOptions so;
  so.out_dir = dir;
  so.tasks_per_job = 4;  // two array tasks: 0, 2, 4, 6 and 1, 3, 5, 7
  so.sbatch = fake_command(d.path / "sbatch", "4242");
  EXPECT_EQ(submit_study_slurm(spec, so).job_id, "4242");
  StudyOptions shard;
  shard.range = std::make_pair(std::size_t{0}, std::size_t{8});
  shard.stride = 2;
  shard.out_dir = dir + "/shards/0";
  run_study(spec, shard);

  WaitOptions w;
  w.poll_s = 0.05;
  w.timeout_s = 0.4;
  w.squeue = fake_command(d.path / "squeue-running", "4242");
  std::vector<std::size_t> heard;
  WaitOutcome r = wait_for_study(dir, w, [&](std::size_t done, std::size_t total, std::size_t) {
    heard.push_back(done);
    EXPECT_EQ(total, 8u);
  });
  EXPECT_TRUE(r.timed_out);
  EXPECT_FALSE(r.job_gone);
  EXPECT_EQ(r.done, 4u);
  EXPECT_FALSE(r.complete());
  EXPECT_EQ(heard, std::vector<std::size_t>{4}) << "progress only when the count changes";

  w.squeue = fake_command(d.path / "squeue-gone", "");  // no such job in the queue any more
  w.timeout_s = 30.0;
  r = wait_for_study(dir, w);
  EXPECT_TRUE(r.job_gone);
  EXPECT_EQ(r.done, 4u);
  EXPECT_LT(r.waited_s, 5.0) << "asked at once, not after queue_check_s";

  shard.range = std::make_pair(std::size_t{1}, std::size_t{8});
  shard.out_dir = dir + "/shards/1";
  run_study(spec, shard);
  w.squeue = (d.path / "squeue-running").string();
  r = wait_for_study(dir, w);
  EXPECT_TRUE(r.complete());
  EXPECT_FALSE(r.timed_out);
  EXPECT_EQ(collect_study(dir).collected, 8u);

  w.poll_s = 0.0;
  EXPECT_THROW(wait_for_study(dir, w), Error);
  EXPECT_THROW(wait_for_study((d.path / "nothing").string()), Error);
}

}  // namespace
}  // namespace softankle::experiment

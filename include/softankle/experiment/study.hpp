#pragma once
// `softankle study run`: the tasks of a study file (config/study.hpp, docs/studies.md), each one closed-loop run of
// `simulate` with its overrides and seed and no per-cycle log, on every core. A task's result depends only on its
// index (its scenario, controller, overrides and seed), never on the order or the machine: the same study gives the
// same table bit for bit. Every finished task is committed to DIR/study.db (SQLite) at once, so a killed study loses
// only the tasks that were running, and a rerun into the same DIR runs only the tasks that are not in it.
#include <cstddef>
#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "softankle/config/overrides.hpp"
#include "softankle/config/study.hpp"

namespace softankle::experiment {

/// One task: what it runs.
struct StudyTask {
  std::size_t index = 0;
  std::string scenario;          ///< the scenario file
  std::string controller;
  std::uint64_t seed = 1;
  config::Overrides overrides;   ///< the grid's and the sample's values, in the study's order of keys
};

/// Every task of the study, in index order: scenario, controller, grid combination (the first axis outermost),
/// sample, seed (innermost). The samples are drawn from the study's sample seed: random, or a Latin hypercube (each
/// parameter's range cut in `count` equal strata, one sample in each, the strata paired at random).
std::vector<StudyTask> expand_study(const config::StudySpec& spec);

/// The override keys of the study's tasks (grid, then sampled), the table's parameter columns.
std::vector<std::string> study_parameter_keys(const config::StudySpec& spec);

/// The metrics a task can keep: every metric of a run's summary (its "metrics" object), the arrays per axis.
const std::vector<std::string>& study_metric_names();

struct StudyOptions {
  std::string out_dir;
  unsigned jobs = 0;             ///< worker threads; 0: the available cores
  bool overwrite = false;        ///< DIR may hold another study: it is replaced
  /// Only the tasks [first, last) (a Slurm array task's chunk); none: all.
  std::optional<std::pair<std::size_t, std::size_t>> range;
};

struct StudyOutcome {
  std::size_t tasks = 0;         ///< in the study
  std::size_t ran = 0;           ///< run now
  std::size_t skipped = 0;       ///< already in DIR/study.db
  std::size_t failed = 0;        ///< of all tasks in the database, those that failed
  std::size_t stopped = 0;       ///< of all tasks in the database, runs the supervisor stopped
  std::string results_csv, database;
  double wall_s = 0.0;
};

/// Called (serialised) after each task: tasks done (skipped ones included), the total, failed so far.
using StudyProgress = std::function<void(std::size_t done, std::size_t total, std::size_t failed)>;

/// Runs the study's tasks that DIR/study.db does not hold yet and writes DIR/results.csv (every task in the database,
/// by index: task, scenario, controller, seed, each parameter, status, error, completed, the supervisor's state and
/// rule, the metrics). Throws softankle::Error for a bad study, a DIR that holds another study (without overwrite) or
/// a file that cannot be written; a task that fails is recorded as failed with its error and the study goes on.
StudyOutcome run_study(const config::StudySpec& spec, const StudyOptions& options, const StudyProgress& progress = {});

}  // namespace softankle::experiment

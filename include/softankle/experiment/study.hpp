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
#include "softankle/core/error.hpp"
#include "softankle/experiment/metrics.hpp"
#include "softankle/runtime/scenario_run.hpp"

namespace softankle::experiment {

/// One task: what it runs.
struct StudyTask {
  std::size_t index = 0;
  std::string scenario;          ///< the scenario file
  std::string controller;
  std::uint64_t seed = 1;
  config::Overrides overrides;   ///< the grid's and the sample's values, in the study's order of keys
};

/// n points in the unit cube [0, 1)^k, point-major (u[j][p]), as a study samples its parameters (and `calibrate` its
/// robots): "random" (uniform, from `seed`), "latin-hypercube" (each coordinate's n equal strata hold one point each,
/// at a uniform place, the strata shuffled independently per coordinate, from `seed`) or "sobol" (the sequence from
/// its point `seed`; 0 starts at the origin).
std::vector<std::vector<double>> unit_samples(const std::string& method, std::size_t n, std::size_t k,
                                              std::uint64_t seed);

/// Every task of the study, in index order: scenario, controller, grid combination (the first axis outermost),
/// sample, seed (innermost). The samples are drawn from the study's sample seed: random, or a Latin hypercube (each
/// parameter's range cut in `count` equal strata, one sample in each, the strata paired at random).
std::vector<StudyTask> expand_study(const config::StudySpec& spec);

/// The override keys of the study's tasks (grid, then sampled), the table's parameter columns.
std::vector<std::string> study_parameter_keys(const config::StudySpec& spec);

/// The metrics a task can keep: every metric of a run's summary (its "metrics" object), the arrays per axis, and
/// Table 7's percentages (ME and AE of each angle in % of its desired peak-to-peak range, `desired_range_deg`).
const std::vector<std::string>& study_metric_names();

/// What one task gave.
struct StudyTaskResult {
  std::string status = "done";   ///< "done" or "failed"
  std::string error;             ///< a failed task's message
  bool completed = false;        ///< the run ended without the supervisor stopping it
  std::string supervisor_state, supervisor_rule;
  std::string supervisor_text;   ///< the rule with what tripped it ("" when it never stopped the run)
  TrackingMetrics tracking;      ///< the run's metrics as computed (the columns below are made of them)
  /// Every metric column ("angle_rmsd_deg[0]", ..., "samples"); a percentage of a zero range is NaN.
  std::vector<std::pair<std::string, double>> metrics;
  double wall_s = 0.0;
  /// The metric `name` ("angle_rmsd_deg[1]"); NaN when absent.
  double metric(const std::string& name) const noexcept;
};

/// Runs one task: `simulate` of its scenario, controller, seed and overrides with no per-cycle log, through the one
/// loop and its supervisor. Never throws: a task that cannot run is "failed" with the message. Deterministic: the
/// same task gives the same metrics bit for bit. `maker`: the controller maker (default: the shipped configuration with
/// the task's "controller." overrides, config::default_controller_maker).
/// `log_dir` non-empty: the run keeps its per-cycle rows and writes them there (log.csv and summary.json, as
/// `simulate --out`); the metrics are the same.
StudyTaskResult run_study_task(const StudyTask& task, const runtime::ControllerMaker* maker = nullptr,
                               const std::string& log_dir = "");

/// The folder of task i's log in a study's DIR when the study keeps logs: DIR/logs/task-<i, 6 digits>.
std::string study_task_log_dir(const std::string& dir, std::size_t index);

struct StudyOptions {
  std::string out_dir;
  unsigned jobs = 0;             ///< worker threads; 0: the available cores
  bool overwrite = false;        ///< DIR may hold another study: it is replaced
  /// Only the tasks [first, last) (a Slurm array task's chunk); none: all.
  std::optional<std::pair<std::size_t, std::size_t>> range;
  /// Every stride-th task of the range from its first (a Slurm array task's share: tasks i, i + C, i + 2C, ...).
  std::size_t stride = 1;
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

// ---- on a Slurm cluster ------------------------------------------------------------------------------------------
// `study run FILE --out DIR --slurm`: a job array of C = ceil(N / K) array tasks, array task i running the study's
// tasks i, i + C, i + 2C, ... (`softankle study run FILE --out DIR/shards/i --range i:N --stride C --jobs 1`), each
// into its own shard; `study collect DIR`
// merges the shards into DIR/study.db and writes the same results.csv as a local run of the same study.

struct SlurmOptions {
  std::string out_dir;
  std::string partition;            ///< "" = the cluster's default
  unsigned max_parallel = 0;        ///< the array's %N throttle; 0 = none
  std::size_t tasks_per_job = 16;   ///< K: study tasks per array task (1 to 100000)
  std::string softankle;            ///< the binary the array tasks run (absolute); "" = this one (/proc/self/exe)
  std::string sbatch = "sbatch";    ///< the submit command
  bool overwrite = false;           ///< DIR may hold another study: it is replaced
  std::vector<std::size_t> only_array_tasks;  ///< non-empty: submit these array tasks only (a resubmission)
};

struct SlurmSubmission {
  std::string job_id;               ///< as sbatch --parsable prints it
  std::string script;               ///< the sbatch script written (DIR/slurm/array-<n>.sbatch)
  std::size_t array_tasks = 0;      ///< submitted
};

/// One job array: its sbatch script is `#!/bin/bash`, "# comment", the #SBATCH lines (job name, array, output, one
/// CPU, partition when given), `set -euo pipefail`, then `body` (which runs with $SLURM_ARRAY_TASK_ID).
struct SlurmArrayJob {
  std::string comment, name;
  std::string array;      ///< "0-7%2", "3,5"
  std::string output;     ///< the --output pattern
  std::string partition;  ///< "" = the cluster's default
  std::string body;
};
/// Tasks one array task takes (`--tasks-per-job`, `--robots-per-job`): 1 to kMaxTasksPerArrayTask.
inline constexpr std::size_t kMaxTasksPerArrayTask = 100000;
/// The problem of a tasks-per-array-task value out of that range, named by `option`; none when it is in range.
std::optional<Problem> tasks_per_array_task_problem(std::size_t per_job, const std::string& option);
/// Writes the script to `script_path`, submits it with `sbatch --parsable` and returns the job id. Throws
/// softankle::Error naming what failed (sbatch missing, or its refusal and message).
std::string submit_slurm_array(const SlurmArrayJob& job, const std::string& script_path,
                               const std::string& sbatch = "sbatch");
/// `s` in single quotes for a POSIX shell.
std::string shell_quote(const std::string& s);
/// The running binary's absolute path (/proc/self/exe), what an array task runs.
std::string self_path();

/// Writes the sbatch script of the study's job array into DIR/slurm/, records the study in DIR/study.db, submits it
/// and returns the job id. Throws softankle::Error naming what failed (sbatch missing, refused: its message).
SlurmSubmission submit_study_slurm(const config::StudySpec& spec, const SlurmOptions& options);

struct CollectOutcome {
  std::size_t tasks = 0;                    ///< in the study
  std::size_t collected = 0;                ///< in the table now
  std::size_t failed = 0, stopped = 0;
  std::vector<std::size_t> missing;         ///< tasks in no shard yet
  std::vector<std::size_t> missing_array_tasks;  ///< the array tasks that hold them
  std::vector<std::size_t> failed_tasks;
  std::size_t tasks_per_job = 0;
  std::string results_csv;
};

/// Merges DIR/shards/*/study.db into DIR/study.db and writes DIR/results.csv. The study file is the one recorded in
/// DIR/study.db, which must be unchanged. Throws softankle::Error for a folder that holds no study or a changed file.
CollectOutcome collect_study(const std::string& dir);

/// How wait_for_study() waits.
struct WaitOptions {
  double poll_s = 0.25;         ///< how often the shards' finished tasks are counted (0.01 to 60) [s]
  double timeout_s = 0.0;       ///< give up after this long; 0 = never [s]
  double queue_check_s = 10.0;  ///< how often the queue is asked whether the last submitted job is still in it [s]
  std::string squeue = "squeue";
};

struct WaitOutcome {
  std::size_t tasks = 0;   ///< in the study
  std::size_t done = 0;    ///< finished (in DIR/study.db or a shard) when the wait ended
  bool job_gone = false;   ///< the last submitted job left the queue with tasks still missing
  bool timed_out = false;
  double waited_s = 0.0;
  bool complete() const noexcept { return done == tasks; }
};

/// Waits until every task of the study in DIR is finished, in DIR/study.db or a shard (each array task writes its
/// tasks into its shard as they finish), counting them every poll_s: reading the shards costs the array tasks next to
/// nothing, unlike asking the scheduler. Ends early when the study's last submitted job (recorded by
/// submit_study_slurm()) is no longer in `squeue` while tasks are still missing (a killed or failed array task), or
/// after timeout_s. `progress` (may be empty) hears (done, total, 0) whenever the count changes. Then
/// collect_study(). Throws softankle::Error for a folder that holds no study, or a poll_s out of its range.
WaitOutcome wait_for_study(const std::string& dir, const WaitOptions& options = {}, const StudyProgress& progress = {});

/// The study of DIR/study.db (its file, checked unchanged) and the Slurm options it was submitted with.
config::StudySpec recorded_study(const std::string& dir, SlurmOptions* submitted = nullptr);

}  // namespace softankle::experiment

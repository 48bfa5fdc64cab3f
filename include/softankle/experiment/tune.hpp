#pragma once
// `softankle tune`: a sliding-mode controller's gains tuned on a study's tasks with NLopt (docs/tuning.md). The free
// parameters are one number per gain, both axes equal ([v, v]), searched in log space within bounds: c1, k1, h and
// beta for BS-SMC; c1, k1, h and a scale of the observer's xi2 for ABS-SMC (whose adaptive law replaces beta). An
// evaluation of a gain vector runs every task of the study with those gains and reduces one metric over the tasks to
// one number (mean, max or 90th percentile), a run the supervisor stopped or that failed counting as a penalty.
// Gains that violate the paper's eq. (47) (control::gain_conditions) are never run: they are NLopt inequality
// constraints, and the objective refuses them. A global search (GN_ISRES) spends about 2/3 of the budget, a local one
// (LN_COBYLA) from its best point the rest; both are seeded, so a tune is the same bit for bit every time. Then the
// tuned and the shipped (calibrated) gains are compared on the same tasks with held-out seeds.
#include <cstddef>
#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "softankle/config/overrides.hpp"
#include "softankle/config/study.hpp"
#include "softankle/control/factory.hpp"
#include "softankle/experiment/study.hpp"

namespace softankle::experiment {

/// One free parameter of a tune: a gain of both axes, or the scale of observer.xi2 (ABS-SMC).
struct TuneParameter {
  std::string name;        ///< "c1", "k1", "h", "beta", "xi2_scale"
  std::string key;         ///< the controller file's key it sets: "gains.c1", ..., "observer.xi2"
  std::string unit;        ///< "1/s", "rad/s", "-"
  double lower = 0.0, upper = 0.0;  ///< the search bounds (> 0: the search is in log space)
};

/// The parameters of a controller with their default bounds: c1, k1 in [0.5, 50] 1/s, h in [5, 500] 1/s, and beta in
/// [0.1, 20] rad/s (bs-smc) or xi2_scale in [0.125, 8] (abs-smc, abs-smc-bounded: xi2 = scale x the shipped file's
/// xi2 per axis, the observer's bandwidth 2 to 128 rad/s around the shipped 16). Throws softankle::Error (key
/// "CONTROLLER") for another name.
std::vector<TuneParameter> tune_parameters(const std::string& controller);

/// The controller overrides ("controller.gains.c1" = "[v, v]", ...) that set the parameters to `values` (in the
/// order of tune_parameters); `shipped` is the controller's shipped configuration (for xi2_scale).
config::Overrides tune_overrides(const std::vector<TuneParameter>& params, const std::vector<double>& values,
                                 const control::ControllerConfig& shipped);
/// The same overrides for the gains of a whole configuration (a written gains.yaml read back): every tuned key with
/// the configuration's per-axis values.
config::Overrides tune_overrides_of(const std::vector<TuneParameter>& params, const control::ControllerConfig& cfg);

/// The objective's metric: a metric of study_metric_names() that measures an error (not samples or
/// desired_range_deg), optionally one axis ("angle_rmsd_deg[0]"). An array metric without an index is the largest of
/// its axes in each task.
struct TuneMetric {
  std::string name;               ///< as given
  std::string base;               ///< without the index
  std::optional<std::size_t> index;
  std::size_t width = 1;          ///< axes of the metric (3 actuators, 2 angles, 1)
};
/// Throws softankle::Error (key "--objective") naming the accepted metrics.
TuneMetric parse_tune_metric(const std::string& text);
/// "A:B": the seeds A, A+1, ..., B-1 (0 <= A < B <= 2147483648, at most 10000). Throws softankle::Error (key
/// "--held-out-seeds").
std::vector<std::uint64_t> parse_seed_range(const std::string& text);

struct TuneOptions {
  std::string controller = "bs-smc";   ///< bs-smc, abs-smc or abs-smc-bounded; the study must list it
  std::string objective = "angle_rmsd_deg";
  std::string statistic = "mean";      ///< over the tasks: mean, max or p90 (linear interpolation)
  int evaluations = 60;                ///< the budget of NLopt evaluations (1 to 100000), the calibrated run apart
  double global_fraction = 2.0 / 3.0;  ///< of the budget for the global search (the local one gets the rest)
  std::vector<std::uint64_t> held_out_seeds{101, 102, 103};  ///< none: no held-out comparison
  unsigned jobs = 0;                   ///< threads per evaluation; 0: the available cores
  /// Bounds that replace the defaults, by parameter name: {"h", {20, 300}}.
  std::vector<std::pair<std::string, std::pair<double, double>>> bounds;
  /// The start of the global search, in the order of tune_parameters (none: the shipped gains, each the mean of its
  /// axes); clamped into the bounds.
  std::optional<std::vector<double>> start;
  double penalty = 1000.0;             ///< a task's value when it failed or the supervisor stopped it
  std::uint64_t nlopt_seed = 1;        ///< nlopt::srand before each search
  std::string out_dir;                 ///< "" = write nothing; else gains.yaml, tune.md, tune.json, history.csv
  bool overwrite = false;              ///< out_dir may hold an earlier tune (its four files are replaced)
  std::string command;                 ///< the command line, for the written files
};

/// Checks the options against the study; throws softankle::Error with every problem (controller, objective,
/// statistic, budget, bounds, start, held-out seeds that overlap the study's, tuned keys in the study's grid).
void validate(const TuneOptions& options, const config::StudySpec& spec);

/// One gain vector's figures over a set of tasks.
struct TuneScore {
  double objective = 0.0;              ///< the statistic of the tasks' values (penalties included)
  std::vector<double> values;          ///< per task: the metric, or the penalty
  std::size_t tasks = 0, stopped = 0, failed = 0;
  /// Median over the tasks that ran (not failed) of every metric column, in results.csv's order.
  std::vector<std::pair<std::string, double>> medians;
};

/// Runs `tasks` with `gains` appended to each task's overrides on options.jobs threads and scores them. Never
/// throws for a task (a failed task is a penalty).
TuneScore score_tasks(const std::vector<StudyTask>& tasks, const config::Overrides& gains, const TuneOptions& options);

/// The study's tasks of the controller options.controller (the others are left out), with `seeds` instead of the
/// study's when given.
std::vector<StudyTask> tune_tasks(const config::StudySpec& spec, const std::string& controller,
                                  const std::optional<std::vector<std::uint64_t>>& seeds = std::nullopt);

/// One evaluation of the search.
struct TuneEvaluation {
  std::size_t index = 0;               ///< 0: the calibrated gains (outside the budget); then 1..N
  std::string phase;                   ///< "calibrated", "global", "local"
  std::vector<double> values;          ///< the parameters
  double objective = 0.0;
  bool feasible = true;                ///< eq. (47) and the rest hold (else not run: 10 x penalty)
  bool ran = true;                     ///< run now (false: infeasible, or the same gains as an earlier evaluation)
  std::size_t stopped = 0, failed = 0;
};

struct TunePhase {
  std::string name;                    ///< "global", "local"
  std::string algorithm;               ///< "GN_ISRES", "LN_COBYLA"
  int budget = 0, evaluations = 0;
  double best = 0.0;                   ///< the best objective after the phase
  std::string result;                  ///< NLopt's result code
};

struct TuneResult {
  TuneOptions options;
  config::StudySpec study;
  std::vector<TuneParameter> parameters;
  std::vector<double> calibrated, tuned;  ///< the parameters (calibrated: the shipped file's, axes' mean)
  control::ControllerConfig calibrated_config, tuned_config;
  std::vector<control::GainCondition> calibrated_conditions, tuned_conditions;
  std::vector<StudyTask> training_tasks;
  TuneScore calibrated_training, tuned_training;
  std::vector<TunePhase> phases;
  std::vector<TuneEvaluation> history;
  std::vector<std::uint64_t> held_out_seeds;
  std::optional<TuneScore> calibrated_held_out, tuned_held_out;
  config::Overrides tuned_overrides;   ///< what the tuned gains are as controller overrides
  std::string gains_yaml;              ///< the tuned controller file's text
  std::vector<std::string> files;      ///< written (gains.yaml, tune.md, tune.json, history.csv)
  double wall_s = 0.0;
};

/// Called after each evaluation (serialised): the evaluation, the budget, the best objective so far.
using TuneProgress = std::function<void(const TuneEvaluation& e, int budget, double best)>;

/// Tunes the controller's gains on the study's tasks (tune_tasks), compares them with the shipped gains on the
/// held-out seeds, and writes the files into options.out_dir. Throws softankle::Error for bad options or a file that
/// cannot be written.
TuneResult tune_controller(const config::StudySpec& spec, const TuneOptions& options,
                           const TuneProgress& progress = {});

/// The shipped controller file of `controller` with the gains of `overrides` (tune_overrides) in place of its own,
/// a header saying where they come from. Throws softankle::Error when the text does not load back to those gains.
std::string tuned_controller_yaml(const std::string& controller, const config::Overrides& overrides,
                                  const std::string& header);

std::string render_tune_markdown(const TuneResult& r);  ///< tune.md
std::string render_tune_json(const TuneResult& r);      ///< tune.json
std::string render_tune_history_csv(const TuneResult& r);  ///< history.csv

}  // namespace softankle::experiment

#pragma once
// `softankle reproduce`: the paper's four experiments (step; sine without subject; sine with each subject; sudden
// resistance in four phases) with each controller, on the simulated robot, in parallel over the available cores;
// then the report (report.hpp), the figures (figures.hpp), every run's CSV log and summary.json
// (docs/experiments.md). Also the frequency sweep of the sine without subject. Not real-time.
#include <array>
#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "softankle/config/overrides.hpp"
#include "softankle/experiment/metrics.hpp"
#include "softankle/experiment/simulate.hpp"
#include "softankle/sim/scenario.hpp"

namespace softankle::experiment {

enum class Experiment { kStep, kSineNoSubject, kSineSubject, kDisturbance };
/// "step", "sine-no-subject", "sine-subject", "disturbance".
const char* to_string(Experiment e) noexcept;
/// A controller's name as the report writes it: "bs-smc" -> "BS-SMC".
std::string display_name(const std::string& controller);

/// One phase of the sudden-resistance test: a force of force_n [N] for duration_s [s] (0 N: no resistance).
struct DisturbancePhase {
  double force_n = 0.0;
  double duration_s = 0.0;
};

/// The protocols as the scenario files give them (scenarios/{step, sine-no-subject, sine-subject-N,
/// disturbance}.yaml, the flags' overrides applied; EXPERIMENTS.md), and the analysis' parameters.
struct Protocol {
  std::uint64_t seed = 1;             ///< every run's seed (the same robot, noise streams and subjects for all)
  double frequency_hz = 0.1;          ///< the sine's frequency f (sine and disturbance tests) [Hz]
  double amplitude_deg = 10.0;        ///< the sine's amplitude A [deg]
  double approach_s = 2.0;            ///< minimum-jerk approach before the sine, not evaluated [s]
  int periods = 4;                    ///< evaluated periods of the sine tests (>= 1)
  double step_time_s = 10.0;          ///< hold at the home pose this long, then the step [s]
  double step_after_s = 10.0;         ///< run this long after the step [s]
  std::array<double, 2> step_target_deg{10.0, 10.0};  ///< the step's target [theta, phi] [deg]
  /// The disturbance test: one cycle of phi_d per phase, after the approach (the paper's Table 6).
  std::vector<DisturbancePhase> phases{{0.0, 0.0}, {10.0, 2.0}, {30.0, 2.0}, {30.0, 3.0}};
  double onset_phase_deg = 0.0;       ///< where in phi_d's cycle each force starts (0: the crest) [deg]
  Vec3 toe_point_m{0.12, 0.0, 0.0};   ///< where the force acts, moving frame [m]
  /// The disturbance test's recovery band [mm]: this, or the largest error of the first phase without resistance
  /// when that is larger (a controller whose undisturbed error exceeds 1 mm would otherwise never recover).
  double recovery_band_mm = 1.0;
  double step_band_fraction = 0.05;   ///< step response band: +- this fraction of the largest actuator step [-]
  double chattering_cutoff_hz = 5.0;  ///< high-frequency power of the pressure commands above this [Hz]
};

/// What reproduce's flags change in the scenario files (nothing when unset).
struct ProtocolOverrides {
  std::optional<std::uint64_t> seed;  ///< every run's seed, 0 .. 2147483647
  std::optional<double> frequency_hz; ///< the sine's frequency, (0, 5] Hz; the runs keep their number of periods
  std::optional<int> periods;         ///< evaluated periods of the sine tests, 1 .. 100 (the disturbance test has one
                                      ///< per phase)
};

/// Length of each run [s].
double step_duration_s(const Protocol& p);
double sine_duration_s(const Protocol& p);         ///< approach + periods / f
double disturbance_duration_s(const Protocol& p);  ///< approach + phases / f

/// The onset time of each phase's cycle [s] (also for a phase without force: the same point of its cycle).
std::vector<double> phase_onsets_s(const Protocol& p);
/// The 2-s window of the sine runs kept at every control period for the control-output figure's zoom: from half a
/// period after the approach [s].
std::pair<double, double> zoom_window_s(const Protocol& p);

/// The paper's experiments as scenario files: step.yaml, sine-no-subject.yaml, sine-subject-1..5.yaml and
/// disturbance.yaml of one directory, the overrides applied.
struct ExperimentScenarios {
  sim::Scenario step, sine_no_subject, disturbance;
  std::array<std::optional<sim::Scenario>, 5> sine_subject;  ///< subjects 1..5 (those asked for)
  /// The scenario of one run (subject 1..5 for kSineSubject).
  const sim::Scenario& of(Experiment e, int subject = 0) const;
};

/// The directory of the shipped scenarios: $SOFTANKLE_SCENARIO_DIR if set and not empty, else scenarios/ beside the
/// shipped configuration (config::default_config_dir()).
std::string default_scenario_dir();

/// Loads the experiments' scenario files from `dir` ("" = the shipped ones) for `subjects` and applies `overrides`;
/// throws softankle::Error for a file that cannot be read, is not what its experiment needs (naming the key), or an
/// override out of range.
ExperimentScenarios load_experiment_scenarios(const std::string& dir, const std::vector<int>& subjects,
                                              const ProtocolOverrides& overrides);
/// The protocol the scenarios hold, with the analysis' parameters of `analysis` (its other fields are not used).
Protocol protocol_of(const ExperimentScenarios& scenarios, const Protocol& analysis);
/// Applies the overrides to one scenario: the seed; a periodic trajectory's frequency and, with it (or with
/// `periods`), the duration: approach + cycles / f, cycles the file's (or the resistance's phases, or `periods`).
void apply_overrides(const ProtocolOverrides& overrides, sim::Scenario* scenario);

// ---------------------------------------------------------------------------------------------------------------
// Results of one run

/// The signals the figures need, kept every `decimation`-th control period (the full log is in the CSV file).
struct Series {
  double dt_s = 0.0;  ///< spacing of the kept samples [s]
  std::vector<double> t_s;
  std::array<std::vector<double>, 3> x_desired_mm, x_mm, pressure_cmd_bar, voltage_v;
  std::array<std::vector<double>, 2> q_desired_deg, q_deg, tau_d_hat_nm, human_torque_nm, external_torque_nm;
  std::vector<double> external_force_n;
  /// Every control period of a short window (the control-output figure's zoom, where chattering shows).
  std::vector<double> zoom_t_s;
  std::array<std::vector<double>, 3> zoom_pressure_cmd_bar;
};

struct StepResult {
  std::array<StepMetrics, 3> actuator;  ///< per actuator, in mm
  std::array<StepMetrics, 2> angle;     ///< per angle, in deg
  double band_mm = 0.0;                 ///< the actuators' response band (half-width) [mm]
};

struct PhaseResult {
  DisturbancePhase phase;
  double onset_s = 0.0, end_s = 0.0;    ///< the phase's evaluated window [s]
  double band_mm = 0.0;                 ///< the recovery band used [mm]
  PhaseMetrics metrics;                 ///< of the largest actuator error, in mm
};

struct RunRecord {
  Experiment experiment = Experiment::kStep;
  std::string controller;
  int subject = 0;                      ///< 0: no subject
  std::string name;                     ///< e.g. "sine-subject-3"
  TrackingMetrics tracking;             ///< over the evaluated window
  std::array<double, 2> desired_range_deg{};  ///< peak-to-peak of the desired angles in the window
  ChatteringIndex chattering;           ///< over the evaluated window (the step: the last 5 s)
  std::optional<StepResult> step;
  std::vector<PhaseResult> phases;      ///< disturbance test only
  std::array<double, 2> observer_correlation{};  ///< corr(tau_d_hat, subject's torque) per axis (with a subject)
  std::array<double, 2> observer_gain{};         ///< least-squares slope of tau_d_hat on the subject's torque
  bool completed = true;                ///< the run reached its duration (false: the supervisor stopped it)
  SupervisorOutcome supervisor;         ///< what the supervisor did (the figures are of the rows before its stop)
  std::uint32_t plant_nonfinite = 0;
  std::size_t force_saturated = 0, pressure_saturated = 0, observer_bound = 0;  ///< flagged periods
  std::string log_path;                 ///< relative to the output directory ("" when not written)
  double wall_s = 0.0;                  ///< time the run took [s]
  Series series;
};

/// One point of the frequency sweep.
struct SweepPoint {
  std::string controller;
  double frequency_hz = 0.0;
  bool ok = false;                      ///< false: the trajectory was refused or the run failed (see error)
  std::string error;
  TrackingMetrics tracking;
  PercentMetrics percent;               ///< worst of both axes
  std::array<double, 2> amplitude_ratio{};  ///< fitted amplitude of q over that of q_d per axis [-]
  std::array<double, 2> phase_lag_deg{};    ///< phase of q_d minus phase of q per axis [deg]
};

struct SweepResult {
  std::vector<SweepPoint> points;       ///< controller-major, frequencies ascending
  double breakdown_me_pct = 25.0;       ///< the criterion: worst-axis ME % above this
  /// Per controller (in the order asked): the lowest swept frequency at which tracking breaks down (0 when it
  /// does not within the sweep).
  std::vector<std::pair<std::string, double>> breakdown_hz;
};

/// "a:b:n" -> n frequencies evenly spaced from a to b (n >= 2, 0 < a < b); or a comma-separated list.
/// Throws std::invalid_argument with a clear message.
std::vector<double> parse_frequency_list(const std::string& spec);

// ---------------------------------------------------------------------------------------------------------------
// The whole reproduction

struct ReproduceOptions {
  std::string out_dir = "results";
  bool overwrite = false;               ///< out_dir may hold an earlier reproduction (report, summary, logs, figures
                                        ///< are removed first)
  std::vector<std::string> controllers{"bs-smc", "abs-smc"};
  std::vector<int> subjects{1, 2, 3, 4, 5};
  std::vector<Experiment> experiments{Experiment::kStep, Experiment::kSineNoSubject, Experiment::kSineSubject,
                                      Experiment::kDisturbance};
  std::string scenario_dir;             ///< the experiments' scenario files ("" = the shipped scenarios/)
  ProtocolOverrides overrides;          ///< what the flags change in them
  Protocol analysis;                    ///< the analysis' parameters (bands, cutoff); its other fields are not used
  unsigned jobs = 0;                    ///< worker threads; 0: the available cores
  bool write_logs = true;               ///< every run's CSV log under logs/
  bool figures = true;                  ///< PNG figures under figures/ (needs gnuplot; a warning otherwise)
  int decimation = 20;                  ///< keep every n-th period for the figures (the zoom keeps every one)
  std::string json_path;                ///< also write summary.json here ("" = no)
  std::vector<double> sweep_frequencies_hz;  ///< non-empty: also sweep the sine without subject over these
  double breakdown_me_pct = 25.0;       ///< sweep: tracking breaks down above this worst-axis ME %
  /// Changed values of the robot, its truth and the subjects ("robot.", "truth.", "subjects." overrides,
  /// config/overrides.hpp) in every run: what `calibrate` and `--uncertainty` vary. Empty: the files as they are.
  config::Overrides model_overrides;
  /// `--uncertainty`: a calibration directory (its sample.json, docs/calibration.md); "" = none. The experiments
  /// are then also run on every robot of the sample with uncertainty_seeds seeds each, and Table 7 and every figure
  /// the paper publishes for BS-SMC are reported as median and 90 % interval beside the default robot's.
  std::string uncertainty_dir;
  int uncertainty_seeds = 1;            ///< seeds per robot of the sample, 1 .. 100 (each robot has its own)
  /// With --uncertainty, `--part I/C`: run only the sample's tasks k (robot k / seeds, its seed k % seeds) with
  /// k % C == I into out_dir/shards/uncertainty-I.jsonl, and nothing else (a Slurm array task). parts 0: everything.
  std::size_t uncertainty_part = 0, uncertainty_parts = 0;
};

/// A figure over a sample of robots: its median and 90 % interval (5th and 95th percentiles, linear
/// interpolation between order statistics), of n values.
struct Interval {
  double median = 0.0, p05 = 0.0, p95 = 0.0;
  std::size_t n = 0;
};
/// The interval of `values` (non-finite values are left out; n = 0 and NaNs when none is left).
Interval interval_of(std::vector<double> values);

/// One published figure's counterpart over the sample.
struct FigureInterval {
  std::string name;                     ///< e.g. "subject 3: actuator 2 ME [mm]"
  double paper = 0.0;                   ///< the paper's BS-SMC figure
  Interval interval;
  bool upper_bound = false;             ///< the paper gives a bound (the step's delay "below 0.5 s")
  /// The interval holds the paper's figure (a bound: some of the sample is within it).
  bool covers() const noexcept {
    return upper_bound ? interval.p05 <= paper : interval.p05 <= paper && paper <= interval.p95;
  }
};

/// What `reproduce --uncertainty` adds: each controller's Table-7 figures and sine figures over the sample.
struct UncertaintyResult {
  std::string sample_file;              ///< the calibration sample read
  std::size_t sets = 0, seeds = 0;      ///< robots of the sample, seeds per robot
  std::size_t runs = 0, stopped_runs = 0;  ///< runs made; of them stopped by the supervisor (their figures kept)
  double wall_s = 0.0;
  /// Tasks (robot x seed) run by this call, and taken from an interrupted run's journals or the array tasks' shards
  /// (out_dir/uncertainty.jsonl, out_dir/shards/uncertainty-I.jsonl; docs/calibration.md).
  std::size_t ran = 0, resumed = 0;
  bool part_only = false;               ///< a `--part` run: its tasks only, no interval, nothing else written
  struct Controller {
    std::string controller;
    /// Table 7: "no_subject.me_pct", "with_subject.rmsd_deg", ... (table7_row's keys), with every robot's value.
    std::vector<std::pair<std::string, Interval>> table7;
    std::vector<std::pair<std::string, std::vector<double>>> table7_values;
    std::vector<FigureInterval> figures;  ///< Tables 1, 2, 4, 5, the step, the resistance test; the paper's BS-SMC beside
  };
  std::vector<Controller> controllers;
};

/// Checks the options (names, subject ids, overrides, analysis); throws softankle::Error with a clear message.
void validate(const ReproduceOptions& o);

struct ReproduceResult {
  ReproduceOptions options;
  Protocol protocol;                    ///< as the scenario files give it, the overrides applied
  std::string version;
  double control_period_s = 0.0;
  std::vector<RunRecord> runs;          ///< experiment-major in the order of options.experiments, then controllers
  std::optional<SweepResult> sweep;
  std::optional<UncertaintyResult> uncertainty;  ///< with --uncertainty
  std::vector<std::string> warnings;    ///< e.g. figures skipped
  std::vector<std::string> figure_files;  ///< written, relative to out_dir
  std::string report_path, summary_path;  ///< absolute or as given
  double runs_wall_s = 0.0, figures_wall_s = 0.0, total_wall_s = 0.0;

  /// The record of (experiment, controller, subject), or null.
  const RunRecord* find(Experiment e, const std::string& controller, int subject = 0) const;
};

/// Progress of the runs: called (serialised) after each run with the number done, the total and the run's label.
using ReproduceProgress = std::function<void(std::size_t done, std::size_t total, const std::string& label)>;

/// Runs every experiment with every controller, writes out_dir/{report.md, summary.json, logs/, figures/}.
/// Throws softankle::Error for bad options or scenario files, a run that fails or a file that cannot be written.
ReproduceResult reproduce(const ReproduceOptions& options, const runtime::ControllerMaker& maker,
                          const ReproduceProgress& progress = {});

/// The runs alone, as reproduce makes them (options.write_logs: also their CSV logs under out_dir/logs, which must
/// exist), without report, summary, figures, sweep or uncertainty; `calibrate` and `--uncertainty` run this for each
/// robot. Throws softankle::Error as reproduce does.
ReproduceResult run_experiments(const ReproduceOptions& options, const runtime::ControllerMaker& maker,
                                const ReproduceProgress& progress = {});

/// The frequency sweep alone (the sine without subject at each frequency, each controller), no files written.
SweepResult sweep_frequency(const ReproduceOptions& options, const runtime::ControllerMaker& maker,
                            const ReproduceProgress& progress = {});

/// Runs fn(i) for i in [0, n) on `jobs` threads (0: the available cores); each index exactly once. The first
/// exception thrown (lowest index) is rethrown after all threads have finished.
void parallel_for(std::size_t n, unsigned jobs, const std::function<void(std::size_t)>& fn);

}  // namespace softankle::experiment

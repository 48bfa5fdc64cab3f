#pragma once
// `softankle calibrate --target paper-bs-smc`: which simulated robots are consistent with the paper's published
// BS-SMC figures (docs/calibration.md). The robot's uncertain parameters (each with a plausible range and its
// source) are drawn by a Latin hypercube over their ranges, each drawn robot runs the paper's experiments with
// BS-SMC (its gains as calibrated), and its figures are compared with the paper's by one discrepancy measure; the
// sets closest to the paper are kept as the calibrated sample (approximate Bayesian computation by rejection, with
// uniform priors and a quantile tolerance). `reproduce --uncertainty DIR` runs both controllers over that sample.
// Nothing of ABS-SMC is tuned: ABS-SMC is not run by the calibration at all.
#include <cstdint>
#include <string>
#include <vector>

#include "softankle/config/overrides.hpp"
#include "softankle/config/uncertainty.hpp"
#include "softankle/experiment/reproduce.hpp"

namespace softankle::experiment {

/// One uncertain parameter of the simulated robot: the override it sets, its plausible range and where that comes
/// from (config/uncertainty.hpp). A parameter with `repeat` > 1 sets a list of that many equal values (both axes).
using UncertainParameter = config::SampledParameter;
/// The calibrated parameters: config/uncertainty.yaml's (the shipped file, read once), in its order. Every range
/// contains the shipped robot's value (a test checks it). Throws softankle::Error when the file does not load.
const std::vector<UncertainParameter>& uncertain_parameters();
/// The overrides that give a robot the parameter values `values` (one per parameter, in order).
config::Overrides parameter_overrides(const std::vector<UncertainParameter>& params, const std::vector<double>& values);

enum class FigureGroup { kSine, kStep, kResistance };
const char* to_string(FigureGroup g) noexcept;

/// One published BS-SMC figure beside ours. The error is the log-ratio in units of ln 1.3, so |error| <= 1 is
/// "within a factor 1.3" (-23 % to +30 %): ln(ours / paper) / ln 1.3 for a figure, the same of (1 + change) for a phase-to-phase change in
/// %, and only the excess for a bound (the paper's "delay below 0.5 s"). A figure we cannot compute (NaN, or a
/// change from zero) and any |error| above kErrorCap count as kErrorCap, so that one figure cannot dominate.
struct FigureCompare {
  std::string name;         ///< e.g. "subject 3: actuator 2 ME [mm]"
  FigureGroup group = FigureGroup::kSine;
  double paper = 0.0, ours = 0.0;
  bool upper_bound = false; ///< the paper gives a bound (ours <= paper is no error)
  bool percent_change = false;
  double error = 0.0;
};
inline constexpr double kErrorCap = 5.0;
/// Every published BS-SMC figure that `r` has (the sine experiments' Tables 1, 2, 4, 5; the step; the resistance
/// test) against the paper's, for `controller`'s runs in r.
std::vector<FigureCompare> compare_to_paper(const ReproduceResult& r, const std::string& controller = "bs-smc");
/// The error of one figure, as FigureCompare describes.
double figure_error(double ours, double paper, bool upper_bound, bool percent_change);

/// The discrepancy of a robot from the paper: the root-mean-square error per group, and over all, the groups
/// weighted equally (the 60 sine figures would otherwise outweigh the step's 3 and the resistance test's 6).
struct Discrepancy {
  double total = 0.0, sine = 0.0, step = 0.0, resistance = 0.0;
  int within = 0;           ///< figures with |error| <= 1 (within a factor 1.3)
  int figures = 0;
};
Discrepancy discrepancy(const std::vector<FigureCompare>& figures);

struct CalibrationOptions {
  std::string target = "paper-bs-smc";  ///< the only target: the paper's BS-SMC figures
  std::string out_dir;
  bool overwrite = false;
  std::size_t sets = 400;               ///< robots drawn, 10 .. 100000
  double accept_fraction = 0.1;         ///< the closest fraction kept as the sample, (0, 1]; at least 5 sets
  std::uint64_t seed = 1;               ///< the Latin hypercube's seed; robot i runs with seed `seed + i`
  unsigned jobs = 0;                    ///< worker threads; 0: the available cores
  std::string scenario_dir;             ///< the experiments' scenario files ("" = the shipped ones)
  ProtocolOverrides overrides;          ///< of the experiments (shorter runs for a quick look)
  std::string json_path;                ///< also write calibration.json here ("" = no)
  /// The parameters drawn and their ranges (empty: uncertain_parameters(); `--ranges FILE`: load_uncertainty(FILE)).
  std::vector<UncertainParameter> parameters;
  std::string ranges_file;              ///< the file `parameters` came from ("" = the shipped ones); for Slurm
  /// `--part I/C`: run only the robots k (0 the shipped one, 1..sets) with k % C == I into DIR/shards/robots-I.jsonl,
  /// and write nothing else (a Slurm array task). parts 0: the whole calibration.
  std::size_t part = 0, parts = 0;
};
void validate(const CalibrationOptions& o);

struct CalibrationSet {
  std::vector<double> values;           ///< one per parameter
  std::uint64_t seed = 0;
  Discrepancy discrepancy;
  std::vector<FigureCompare> figures;
  bool completed = true;                ///< every run reached its end (else the supervisor stopped one)
  std::string stopped_by;               ///< the rule of the first run the supervisor stopped ("" when none)
  bool accepted = false;
};

struct CalibrationResult {
  CalibrationOptions options;
  std::vector<UncertainParameter> parameters;
  CalibrationSet shipped;               ///< the shipped robot (no override, the scenarios' seed), for comparison
  std::vector<CalibrationSet> sets;     ///< in the order drawn
  std::vector<std::size_t> accepted;    ///< indices into sets, closest first
  double tolerance = 0.0;               ///< the largest accepted discrepancy
  double wall_s = 0.0;
  bool part_only = false;               ///< a `--part` run: `sets` holds its robots only, nothing was selected or written
  std::size_t ran = 0;                  ///< robots run by this call
  std::size_t resumed = 0;              ///< robots (the shipped one included) taken from an interrupted run's DIR/robots.jsonl
  std::string report_path, json_path, sample_path;
  std::string json;                     ///< calibration.json's content, as written
};

/// Runs the calibration and writes out_dir/{report.md, calibration.json, sample.json}. Progress: one call per robot.
/// Throws softankle::Error for bad options, a run that fails or a file that cannot be written.
CalibrationResult calibrate(const CalibrationOptions& options, const runtime::ControllerMaker& maker,
                            const ReproduceProgress& progress = {});

/// A computation of numbered tasks as a Slurm job array (`calibrate --slurm`, `reproduce --uncertainty --slurm`):
/// C = ceil(tasks / per_job) array tasks, array task I running the same command with `--part I/C --jobs 1`, the
/// tasks k with k % C == I, into DIR/shards/. The same command without --slurm then collects: it takes every task of
/// the shards, runs any task they lack here, and writes the files a local run writes (the same).
struct SlurmParts {
  std::string partition;             ///< "" = the cluster's default
  unsigned max_parallel = 0;         ///< the array's %N throttle; 0 = none
  std::size_t per_job = 16;          ///< tasks per array task, 1 .. 100000
  std::string softankle;             ///< the binary the array tasks run; "" = this one
  std::string sbatch = "sbatch";
};
struct SlurmPartsSubmission {
  std::string job_id, script;
  std::size_t array_tasks = 0;
};
/// DIR/shards/robots-I.jsonl: where `--part I/C` appends its robots.
std::string calibration_shard_file(const std::string& dir, std::size_t part);
/// `calibrate --slurm`, its tasks the robots (the shipped one, then the drawn ones): checks the options, prepares DIR
/// (as a calibration does: new, empty, --overwrite, or an unfinished calibration's with the same options), writes
/// DIR/slurm/calibrate-<n>.sbatch and submits it. Throws softankle::Error.
SlurmPartsSubmission submit_calibration_slurm(const CalibrationOptions& options, const SlurmParts& slurm);

/// A calibrated sample as `--uncertainty` reads it (DIR/sample.json, or the file itself).
struct CalibrationSample {
  std::string file;
  struct Robot {
    config::Overrides overrides;
    std::uint64_t seed = 1;
  };
  std::vector<Robot> robots;
};
/// Reads and checks a sample; throws softankle::Error naming the file and what is wrong.
CalibrationSample load_calibration_sample(const std::string& dir_or_file);
/// The shipped calibration's directory (config/calibration beside the shipped configuration).
std::string shipped_calibration_dir();

/// `reproduce --uncertainty --slurm`: the runs over the sample (robot x seed) as the job array of SlurmParts, each
/// array task `softankle reproduce --uncertainty SAMPLE --part I/C` with the same experiments; the same reproduce
/// without --slurm then collects them, runs the main reproduction and any task the shards lack, and writes what a
/// local run writes. Checks the options (options that the array tasks' command line cannot carry are refused),
/// prepares out_dir and submits DIR/slurm/uncertainty-<n>.sbatch. Throws softankle::Error.
SlurmPartsSubmission submit_uncertainty_slurm(const ReproduceOptions& options, const SlurmParts& slurm);

}  // namespace softankle::experiment

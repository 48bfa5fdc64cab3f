#pragma once
// `softankle identify`: fitting the model to a robot's logs (docs/identification.md). The logs are the CSV logs of
// `simulate` and `run` (the same columns from the simulated and from a real robot). Two fits, each nonlinear least
// squares (Ceres Solver) with each parameter's standard error, 95 % interval and correlations, a warning for each
// parameter the logs cannot identify, and validation on data not used for the fit:
//   - the valves (--model valve): the measured muscle pressures predicted from the commands;
//   - the platform (--model muscle, hysteresis, friction): the measured angles predicted from the measured
//     pressures, through the muscles' force law, their hysteresis, the capstans and the joint's friction.
// Outside the real-time path only.
#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "softankle/core/types.hpp"
#include "softankle/model/params.hpp"

namespace softankle::experiment {

/// The valve channels of one log (log.csv): the period, the commands the valves got (after the supervisor), the
/// measured pressures, and the true pressures when the log is the simulated robot's (empty otherwise).
struct ValveLog {
  std::string file;
  double period_s = 0.001;
  std::vector<double> t_s;
  std::vector<std::uint8_t> vent;
  std::array<std::vector<double>, 3> voltage_v, pressure_bar, true_pressure_bar;
  std::size_t size() const { return t_s.size(); }
};
/// Reads a log's valve channels (t_s, vent, u1_V..u3_V, p1_bar..p3_bar, p*_true_bar when present). Throws Error
/// naming the file and the column when one is missing, and when the log is too short (< 1 s) or not evenly sampled.
ValveLog read_valve_log(const std::string& log_csv);

/// The valve model's parameters that identification fits, beside those it takes from the robot file.
struct ValveModel {
  model::ValveParams valve;  ///< the map, the tables (time_constant_scale 1), the catalogue errors
  Vec3 repeat_offset_fs = Vec3::Zero();  ///< each regulator's own offset, fraction of full scale
  bool accuracy = true;                  ///< apply the catalogue errors (linearity, hysteresis, offsets)
  double supply_pa = 7e5;
  int substeps = 2;  ///< RK4 sub-steps per period, as the robot file's integrator
};

/// The three muscles' pressures [bar] that `m` predicts for a log's commands, from `first` samples on (the states
/// start from the measured pressures averaged over the first 20 ms): the plant's regulator and muscle volume exactly
/// (sim/plant.cpp: the voltage map and catalogue errors, the dead-time line, the first-order lag, RK4 sub-steps).
/// Sample k is the pressure at the log's row k, after the commands of rows < k. `count` rows (0: all).
std::array<std::vector<double>, 3> predict_valve_pressures(const ValveLog& log, const ValveModel& m,
                                                           std::size_t count = 0);

struct IdentifiedParameter {
  std::string name;  ///< the robot file's key ("valve.time_constant_s[2]") or the regulator's offset
  std::string unit;
  double start = 0.0;  ///< the robot file's value the fit started from
  double value = 0.0;
  double stderr_value = 0.0;  ///< NaN when not identifiable
  double ci_lo = 0.0, ci_hi = 0.0;  ///< 95 % interval (NaN when not identifiable)
  bool identifiable = false;
  bool fitted = true;  ///< false: held at its start value (not excited by the logs, or held by choice)
  std::optional<double> truth;  ///< the simulated robot's value (the logs' summary.json)
  std::string note;             ///< why it is not identifiable, or held
};

/// The platform's channels of one log: the period, the measured pressures (the input of the platform's model), the
/// goniometers' angles (its output), and the true angles when the log is the simulated robot's (empty otherwise).
struct MechanicsLog {
  std::string file;
  double period_s = 0.001;
  std::vector<double> t_s;
  std::array<std::vector<double>, 3> pressure_bar;
  std::array<std::vector<double>, 2> angle_deg, true_angle_deg;  ///< theta, phi
  std::size_t size() const { return t_s.size(); }
};
/// Reads a log's platform channels (t_s, p1_bar..p3_bar, theta_deg, phi_deg, theta/phi_true_deg when present).
/// Throws Error naming the file, the column and the row, as read_valve_log.
MechanicsLog read_mechanics_log(const std::string& log_csv);

/// The platform's model that identification fits: the robot file's geometry, weighed body and muscle law, with the
/// fitted per-muscle strengths and unmodelled effects.
struct MechanicsModel {
  model::RobotParams robot;  ///< muscle_force_scale and effects are the fitted ones
  int substeps = 2;          ///< RK4 sub-steps per period, as the robot file's integrator
};

/// The platform's angles [deg] (theta, phi) that `m` predicts from a log's measured pressures, from rest at the
/// log's first angles (averaged over the first 20 ms): the plant's muscles and platform exactly (sim/plant.cpp: the
/// force law with its per-muscle strength and hysteresis state, muscle damping, the capstans, the joint's friction,
/// the rigid body), the pressure linear between rows, RK4 with the robot file's sub-steps. Sample k is the angle at
/// row k. `count` rows (0: all).
std::array<std::vector<double>, 2> predict_mechanics_angles(const MechanicsLog& log, const MechanicsModel& m,
                                                            std::size_t count = 0);

struct SignalValidation {
  std::string file, signal;  ///< the log, "p1_bar".."p3_bar" or "theta_deg", "phi_deg"
  std::string unit = "bar";
  std::size_t samples = 0;
  double rmse = 0.0;          ///< [unit]
  double fit_pct = 0.0;       ///< 100 (1 - |y - yhat| / |y - mean y|)
  double max_autocorrelation = 0.0;  ///< the largest |rho_k| of the residuals, lags 1..50
  double outside_band_fraction = 0.0;  ///< of those lags, the fraction outside the 99 % band +-2.576/sqrt(N)
};

struct IdentifyRequest {
  std::vector<std::string> logs;             ///< the fit's logs (log.csv)
  std::vector<std::string> validation_logs;  ///< held out; none: each log's last holdout_fraction
  std::string model = "valve";  ///< valve, muscle, hysteresis, friction or all
  std::string robot_file;  ///< the robot file the fit starts from and whose other values it keeps ("": shipped)
  /// The muscles' force law for the platform's fits: "" (the robot file's), sarosi, tondu-lopez, chou-hannaford, or
  /// compare (each fitted, the best by AIC kept).
  std::string law;
  /// The weighed platform (without a foot), in place of the robot file's: its mass [kg] (the inertia scaled with it)
  /// and its centre of mass [mm, moving frame]. The muscles' common strength is fixed by gravity alone.
  std::optional<double> mass_kg;
  std::optional<Vec3> com_mm;
  double holdout_fraction = 0.3;
  int threads = 0;  ///< 0: every core
  std::function<void(int iteration, double cost)> progress;
};

/// One force law's fit, for the comparison by Akaike's information criterion.
struct LawFit {
  std::string law;
  std::size_t samples = 0;
  int parameters = 0;  ///< the fitted ones
  double rss = 0.0;    ///< [deg^2]
  double aic = 0.0;    ///< N ln(RSS / N) + 2 k
  bool chosen = false;
};

struct IdentifyResult {
  std::string model;
  std::vector<IdentifiedParameter> parameters;
  std::vector<std::string> correlated_names;  ///< the identifiable parameters, the correlation's order
  Eigen::MatrixXd correlation;
  std::vector<SignalValidation> validation;
  double min_fit_pct = 0.0;
  double residual_sigma = 0.0;  ///< the (last) fit's residual standard deviation [residual_unit]
  std::string residual_unit = "bar";
  double inflation = 1.0;  ///< the covariance's factor for the residuals' autocorrelation (1 + 2 sum rho_k, >= 1)
  double condition = 0.0;  ///< of the scaled information matrix of the fitted parameters
  std::size_t fit_samples = 0;
  int iterations = 0;
  std::string termination;
  std::vector<std::string> warnings;
  bool has_valve = false, has_mechanics = false;  ///< which fits ran
  ValveModel fitted;
  MechanicsModel mechanics;
  std::vector<LawFit> laws;  ///< the force laws compared (empty: one law fitted)
  std::string robot_file;  ///< the file it started from
  bool has_truth = false;
};

/// Fits the model to the logs. Throws Error for bad input (a log or the robot file unreadable, a column missing, a
/// model that is not built, a holdout fraction outside [0.1, 0.9] without validation logs).
IdentifyResult identify(const IdentifyRequest& request);

/// The result as JSON text (docs/identification.md: {"parameters": {NAME: {"value", "stderr", "ci95", "identifiable",
/// "truth"?}}, "validation": {...}, ...}).
std::string identification_json(const IdentifyResult& result);

struct IdentifyFiles {
  std::string json, report, robot, truth, figure, platform_figure;  ///< a figure "" when its fit did not run
};
/// Writes DIR/identification.json, report.md, robot.yaml (the robot file with the fitted values, loadable as it is),
/// truth.yaml (the simulated robot is this robot), valve.png and platform.png (measured vs predicted and the
/// residuals, on validation data, for the fits that ran). An existing identification.json in DIR is an error unless `overwrite`. Throws Error.
IdentifyFiles write_identification(const IdentifyResult& result, const std::string& out_dir, bool overwrite);

}  // namespace softankle::experiment

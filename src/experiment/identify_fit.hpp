#pragma once
// The least-squares engine that every model of `softankle identify` fits with (docs/identification.md, "The
// estimator"): what the logs excite, Levenberg-Marquardt in Ceres within the bounds with a forward-difference
// Jacobian computed by threads over the parameters (the same bit for bit on any number of threads), the covariance
// inflated by the residuals' autocorrelation, and the identifiability of each parameter. Private to the experiment
// layer: the models (the valves, the platform's muscles and friction) give it their parameters and residuals.
#include <Eigen/Core>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "softankle/experiment/identify.hpp"

namespace softankle::experiment::detail {

struct FitParameter {
  std::string name, unit;
  double lo = 0.0, hi = 0.0;  ///< the fit's bounds
  double scale = 1.0;         ///< its catalogue magnitude: an interval wider than this is not an identification
  double step = 1e-6;         ///< the smallest difference step
  /// >= 0: the parameter moves only the residual rows of this group (the residual function is then told, and may
  /// copy the other rows); -1: every row.
  int group = -1;
  /// true: a parameter local to part of the data (a valve table's knot): not identified, it goes back to the start
  /// value and the rest is fitted again; false: it keeps its fitted value, flagged.
  bool local = false;
  /// Non-empty: held at its start value from the outset, for this reason (a parameter the logs cannot tell from
  /// others by construction).
  std::string hold;
};

struct FitProblem {
  std::vector<FitParameter> params;
  std::vector<double> start;    ///< the robot file's values (reported as `start`, and where a lost one goes back)
  std::vector<double> initial;  ///< where the fit starts (clamped to the bounds; empty: start)
  std::size_t rows = 0;
  std::vector<std::size_t> segment_rows;  ///< the rows of each residual segment, in order (for the autocorrelation)
  /// The fit's residuals (measured minus predicted) at theta; with only_group >= 0 and same given, the rows of the
  /// other groups may be copied from *same.
  std::function<std::vector<double>(const std::vector<double>& theta, int only_group, const std::vector<double>* same)>
      residuals;
  /// Why parameter j is not excited by the logs (a warning's text).
  std::function<std::string(int j)> not_excited;
  int threads = 1;
  int max_iterations = 60;  ///< Levenberg-Marquardt iterations per pass
  std::function<void(int iteration, double cost)> progress;
};

struct FitOutcome {
  std::vector<double> value;
  std::vector<char> held, identifiable;
  std::vector<std::string> note;
  std::vector<int> ident;  ///< the parameters with a covariance (cov's order)
  Eigen::MatrixXd cov;
  double sigma = 0.0, inflation = 1.0, condition = 0.0;
  int iterations = 0;
  std::string termination;
  std::vector<std::string> warnings;
};

/// Fits the problem (docs/identification.md, "The estimator"). Throws Error when Ceres fails.
FitOutcome fit_least_squares(const FitProblem& problem);

/// The outcome as IdentifiedParameter rows, the correlation of the identifiable ones, and the fit's figures, added to
/// *res (truth[j]: the simulated robot's value, when known).
void add_fit_to_result(const FitProblem& problem, const FitOutcome& outcome,
                       const std::vector<std::optional<double>>& truth, IdentifyResult* res);

/// One validated signal: RMSE, fit percentage and residual autocorrelation of y against its prediction on rows
/// [skip, count).
SignalValidation validate_signal(const std::string& file, const std::string& signal, const std::string& unit,
                                 const std::vector<double>& y, const std::vector<double>& yhat, std::size_t skip,
                                 std::size_t count);

/// A log's median period [s], after checking its rows: a period in [0.1, 20] ms, at least 1 s long, rows one period
/// apart (no gap over 5 periods, never back in time). Throws Error naming the file, t_s and the row.
double check_log_timing(const std::string& log_csv, const std::vector<double>& t_s);
/// Autocorrelation of r at lags 1..lags.
std::vector<double> autocorrelation(const std::vector<double>& r, int lags);
/// "0.0123" with 5 significant digits, "—" when not finite.
std::string format_value(double x);

constexpr int kAutoLags = 50;

/// The robot file an identification starts from: the request's, or the one the first log's run used (its
/// summary.json), or the shipped one.
std::string identify_robot_file(const IdentifyRequest& req);
/// Throws Error when a fit would have fewer than `least` or more than 3 million residual rows (`what`: the signals).
void check_fit_rows(std::size_t rows, const char* what, std::size_t least = 1000);
/// The valves' fit (identify.cpp) and the platform's (identify_mechanics.cpp), added to *res.
void identify_valve(const IdentifyRequest& req, const model::RobotParams& robot, IdentifyResult* res);
void identify_mechanics(const IdentifyRequest& req, const model::RobotParams& robot, IdentifyResult* res);

}  // namespace softankle::experiment::detail

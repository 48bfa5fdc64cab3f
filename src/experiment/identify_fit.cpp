#include "identify_fit.hpp"

#include <ceres/ceres.h>
#include <fmt/format.h>

#include <Eigen/Eigenvalues>
#include <Eigen/LU>
#include <algorithm>
#include <cmath>
#include <limits>
#include <thread>

#include "softankle/core/error.hpp"

namespace softankle::experiment::detail {

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

using Residuals = std::function<std::vector<double>(const std::vector<double>&, int, const std::vector<double>*)>;

// The whole fit as one residual block for Ceres: the residuals of every segment, and their Jacobian by forward
// differences with threads over the parameters (each column by one thread, the same arithmetic on any number of
// them: the fit is the same bit for bit on one core or many; Ceres itself runs on one thread).
class FitCost final : public ceres::CostFunction {
 public:
  FitCost(const FitProblem& p, std::vector<char> held) : p_(p), held_(std::move(held)) {
    set_num_residuals(static_cast<int>(p.rows));
    mutable_parameter_block_sizes()->push_back(static_cast<int>(p.params.size()));
  }
  bool Evaluate(double const* const* x, double* residuals, double** jacobians) const override {
    const auto np = p_.params.size();
    const std::vector<double> theta(x[0], x[0] + np);
    const std::vector<double> r0 = p_.residuals(theta, -1, nullptr);
    const std::size_t rows = p_.rows;
    for (std::size_t k = 0; k < rows; ++k) {
      if (!std::isfinite(r0[k])) return false;
      residuals[k] = r0[k];
    }
    if (jacobians == nullptr || jacobians[0] == nullptr) return true;
    double* J = jacobians[0];
    std::vector<std::thread> pool;
    std::vector<char> good(np, 1);
    const int threads = std::max(1, p_.threads);
    for (int t = 0; t < threads; ++t) {
      pool.emplace_back([&, t] {
        for (std::size_t j = static_cast<std::size_t>(t); j < np; j += static_cast<std::size_t>(threads)) {
          if (held_[j] != 0) {
            for (std::size_t k = 0; k < rows; ++k) J[k * np + j] = 0.0;
            continue;
          }
          std::vector<double> th = theta;
          const double h = std::max(p_.params[j].step, 1e-6 * std::abs(th[j]));
          th[j] += h;
          const std::vector<double> r = p_.residuals(th, p_.params[j].group, &r0);
          for (std::size_t k = 0; k < rows; ++k) {
            const double d = (r[k] - r0[k]) / h;
            if (!std::isfinite(d)) good[j] = 0;
            J[k * np + j] = d;
          }
        }
      });
    }
    for (auto& th : pool) th.join();
    bool ok = true;
    for (char g : good) ok = ok && g != 0;
    return ok;
  }

 private:
  const FitProblem& p_;
  std::vector<char> held_;
};

// The Jacobian of the predictions (minus that of the residuals) by finite differences, threads over the parameters:
// forward for the excitation before the fit, central for the covariance after it.
Eigen::MatrixXd prediction_jacobian(const FitProblem& p, const std::vector<double>& theta, bool central) {
  const std::vector<double> r0 = central ? std::vector<double>{} : p.residuals(theta, -1, nullptr);
  const auto np = static_cast<int>(p.params.size());
  Eigen::MatrixXd J(static_cast<Eigen::Index>(p.rows), np);
  std::vector<std::thread> pool;
  const int threads = std::max(1, p.threads);
  for (int t = 0; t < threads; ++t) {
    pool.emplace_back([&, t] {
      for (int j = t; j < np; j += threads) {
        const auto ju = static_cast<std::size_t>(j);
        std::vector<double> tp = theta, tm = theta;
        const double hstep = std::max(p.params[ju].step, 1e-6 * std::abs(theta[ju]));
        tp[ju] += hstep;
        tm[ju] -= hstep;
        const auto rp = p.residuals(tp, central ? -1 : p.params[ju].group, central ? nullptr : &r0);
        const auto rm = central ? p.residuals(tm, -1, nullptr) : r0;
        const double span = central ? 2.0 * hstep : hstep;
        for (std::size_t k = 0; k < p.rows; ++k) J(static_cast<Eigen::Index>(k), j) = -(rp[k] - rm[k]) / span;
      }
    });
  }
  for (auto& th : pool) th.join();
  return J;
}

}  // namespace

std::vector<double> autocorrelation(const std::vector<double>& r, int lags) {
  std::vector<double> rho(static_cast<std::size_t>(lags), 0.0);
  const std::size_t n = r.size();
  if (n < 2) return rho;
  double mean = 0.0;
  for (double x : r) mean += x;
  mean /= static_cast<double>(n);
  double c0 = 0.0;
  for (double x : r) c0 += (x - mean) * (x - mean);
  if (!(c0 > 0.0)) return rho;
  for (int l = 1; l <= lags && static_cast<std::size_t>(l) < n; ++l) {
    double c = 0.0;
    for (std::size_t k = static_cast<std::size_t>(l); k < n; ++k) c += (r[k] - mean) * (r[k - static_cast<std::size_t>(l)] - mean);
    rho[static_cast<std::size_t>(l - 1)] = c / c0;
  }
  return rho;
}

std::string format_value(double x) {
  if (!std::isfinite(x)) return "—";
  return fmt::format("{:.5g}", x);
}

double check_log_timing(const std::string& log_csv, const std::vector<double>& t_s) {
  const std::size_t n = t_s.size();
  if (n < 2) throw Error(Problem{log_csv, "", "", "at least 1 s of a log", 0, "the log has fewer than two rows"});
  double period = 0.0;
  std::vector<double> dt(n - 1);
  for (std::size_t k = 1; k < n; ++k) dt[k - 1] = t_s[k] - t_s[k - 1];
  std::vector<double> sorted = dt;
  std::nth_element(sorted.begin(), sorted.begin() + static_cast<std::ptrdiff_t>(sorted.size() / 2), sorted.end());
  period = sorted[sorted.size() / 2];
  if (!(period >= 1e-4 && period <= 0.02)) {
    throw Error(Problem{log_csv, "t_s", fmt::format("{}", period), "a period in [0.1, 20] ms", 0,
                        "the log's median period"});
  }
  if (t_s.back() - t_s.front() < 1.0) {
    throw Error(Problem{log_csv, "t_s", fmt::format("{}", t_s.back() - t_s.front()), "at least 1 s", 0,
                        "the log is too short to identify from"});
  }
  for (std::size_t k = 0; k < dt.size(); ++k) {
    if (!(dt[k] > 0.0) || dt[k] > 5.0 * period) {
      throw Error(Problem{log_csv, "t_s", fmt::format("{}", t_s[k + 1]), "rows one period apart", static_cast<int>(k + 3),
                          "the log has a gap or goes back in time here (a lost stretch cannot be predicted)"});
    }
  }
  return period;
}

FitOutcome fit_least_squares(const FitProblem& prob) {
  const auto np = static_cast<int>(prob.params.size());
  const auto& info = prob.params;
  FitOutcome out;
  out.held.assign(info.size(), 0);
  out.identifiable.assign(info.size(), 0);
  out.note.assign(info.size(), "");
  std::vector<double> theta = prob.initial.empty() ? prob.start : prob.initial;
  for (std::size_t j = 0; j < info.size(); ++j) theta[j] = std::clamp(theta[j], info[j].lo, info[j].hi);

  for (std::size_t j = 0; j < info.size(); ++j) {
    if (info[j].hold.empty()) continue;
    out.held[j] = 1;
    out.note[j] = info[j].hold;
    theta[j] = std::clamp(prob.start[j], info[j].lo, info[j].hi);
  }
  // 1. What the logs excite: a parameter whose column is (nearly) zero is held at its start value.
  {
    const Eigen::MatrixXd J0 = prediction_jacobian(prob, theta, false);  // forward: only whether a column is zero
    double most = 0.0;
    std::vector<double> s(info.size());
    for (int j = 0; j < np; ++j) {
      s[static_cast<std::size_t>(j)] = J0.col(j).norm() * info[static_cast<std::size_t>(j)].scale;
      if (out.held[static_cast<std::size_t>(j)] == 0) most = std::max(most, s[static_cast<std::size_t>(j)]);
    }
    for (int j = 0; j < np; ++j) {
      const auto ju = static_cast<std::size_t>(j);
      if (out.held[ju] != 0) continue;  // held by choice
      if (!(s[ju] > 1e-6 * most)) {
        out.held[ju] = 1;
        out.note[ju] = prob.not_excited ? prob.not_excited(j) : "not excited by these logs";
        out.warnings.push_back(fmt::format("{}: {}; held at the robot file's {}", info[ju].name, out.note[ju],
                                           format_value(prob.start[ju])));
      }
    }
  }

  // 2. The fit: Levenberg-Marquardt (Ceres), within the bounds, forward differences (FitCost). 3. The covariance. A
  // local parameter the fit leaves without an identification (not excited at the fitted values, collinear with
  // others, or an interval wider than its catalogue magnitude), and any parameter not excited at the fitted values,
  // goes back to the robot file's value and the rest is fitted again (at most twice): robot.yaml holds no local value
  // the logs did not determine.
  std::vector<int> free;
  const std::vector<std::string> excitation_warnings = out.warnings;
  for (int pass = 0;; ++pass) {
    out.warnings = excitation_warnings;
    for (int j = 0; j < np; ++j) {
      const auto ju = static_cast<std::size_t>(j);
      if (out.held[ju] != 0 && !out.note[ju].empty() && pass > 0 && out.note[ju].find("held at") != std::string::npos) {
        out.warnings.push_back(info[ju].name + ": " + out.note[ju]);
      }
    }
    {
      ceres::Problem problem;
      problem.AddResidualBlock(new FitCost(prob, out.held), nullptr, theta.data());
      std::vector<int> constant;
      for (int j = 0; j < np; ++j) {
        if (out.held[static_cast<std::size_t>(j)] != 0) constant.push_back(j);
      }
      if (!constant.empty()) problem.SetManifold(theta.data(), new ceres::SubsetManifold(np, constant));
      for (int j = 0; j < np; ++j) {
        if (out.held[static_cast<std::size_t>(j)] != 0) continue;
        problem.SetParameterLowerBound(theta.data(), j, info[static_cast<std::size_t>(j)].lo);
        problem.SetParameterUpperBound(theta.data(), j, info[static_cast<std::size_t>(j)].hi);
      }
      struct Progress : ceres::IterationCallback {
        const FitProblem* prob;
        ceres::CallbackReturnType operator()(const ceres::IterationSummary& s) override {
          if (prob->progress) prob->progress(s.iteration, s.cost);
          return ceres::SOLVER_CONTINUE;
        }
      } progress;
      progress.prob = &prob;
      ceres::Solver::Options o;
      o.linear_solver_type = ceres::DENSE_NORMAL_CHOLESKY;
      o.num_threads = 1;  // the threads are the cost's (FitCost)
      o.max_num_iterations = prob.max_iterations;
      o.function_tolerance = 1e-7;  // of the cost: a change in chi-square of about 0.01, far below one
      o.gradient_tolerance = 1e-14;
      o.parameter_tolerance = 1e-8;
      o.logging_type = ceres::SILENT;
      o.callbacks.push_back(&progress);
      ceres::Solver::Summary summary;
      ceres::Solve(o, &problem, &summary);
      out.iterations += static_cast<int>(summary.iterations.size());
      out.termination = ceres::TerminationTypeToString(summary.termination_type);
      if (summary.termination_type == ceres::FAILURE) {
        throw Error(Problem{"", "identify", "", "", 0, "the fit failed: " + summary.message});
      }
      if (summary.termination_type == ceres::NO_CONVERGENCE) {
        out.warnings.push_back(fmt::format("the fit stopped after {} iterations without converging", out.iterations));
      }
    }

    // 3. The covariance: sigma^2 (J'J)^-1 on the identifiable parameters, sigma from the fit's residuals, inflated by
    //    their autocorrelation (model error the noise alone does not explain).
    const std::vector<double> r_fit = prob.residuals(theta, -1, nullptr);
    const Eigen::MatrixXd J = prediction_jacobian(prob, theta, true);
    free.clear();
    {
      // A parameter excited at the start may not be at the fit's values (a knot the start's pressures reached and the
      // fitted ones do not): without a column it has no interval.
      double most = 0.0;
      for (int j = 0; j < np; ++j) most = std::max(most, J.col(j).norm() * info[static_cast<std::size_t>(j)].scale);
      for (int j = 0; j < np; ++j) {
        const auto ju = static_cast<std::size_t>(j);
        if (out.held[ju] != 0) continue;
        if (J.col(j).norm() * info[ju].scale > 1e-6 * most) {
          free.push_back(j);
        } else {
          out.note[ju] = "not excited at the fitted values";
          out.warnings.push_back(info[ju].name + ": " + out.note[ju] + "; no interval");
        }
      }
    }
    double rss = 0.0;
    for (double x : r_fit) rss += x * x;
    const double dof = std::max(1.0, static_cast<double>(prob.rows) - static_cast<double>(free.size()));
    out.sigma = std::sqrt(rss / dof);
    {
      double kappa = 1.0;
      std::size_t at = 0;
      for (const std::size_t n : prob.segment_rows) {
        const std::vector<double> seg(r_fit.begin() + static_cast<std::ptrdiff_t>(at),
                                      r_fit.begin() + static_cast<std::ptrdiff_t>(at + n));
        at += n;
        const auto rho = autocorrelation(seg, 200);
        double sum = 0.0;
        for (double x : rho) {
          if (x < 0.05) break;
          sum += x;
        }
        kappa = std::max(kappa, 1.0 + 2.0 * sum);
      }
      out.inflation = kappa;
    }
    out.ident.clear();
    {
      const auto nf = static_cast<Eigen::Index>(free.size());
      Eigen::MatrixXd Jf(J.rows(), nf);
      for (Eigen::Index c = 0; c < nf; ++c) Jf.col(c) = J.col(free[static_cast<std::size_t>(c)]);
      const Eigen::MatrixXd info_m = Jf.transpose() * Jf;
      const Eigen::VectorXd d = info_m.diagonal().cwiseSqrt();
      const Eigen::MatrixXd A = d.cwiseInverse().asDiagonal() * info_m * d.cwiseInverse().asDiagonal();
      Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(A);
      const Eigen::VectorXd lam = eig.eigenvalues();
      out.condition = lam.maxCoeff() / std::max(lam.minCoeff(), 1e-300);
      std::vector<bool> collinear(free.size(), false);
      for (Eigen::Index k = 0; k < nf; ++k) {
        if (lam[k] >= 1e-10 * lam.maxCoeff()) continue;
        std::vector<std::string> names;
        for (Eigen::Index c = 0; c < nf; ++c) {
          if (std::abs(eig.eigenvectors()(c, k)) >= 0.3) {
            collinear[static_cast<std::size_t>(c)] = true;
            names.push_back(info[static_cast<std::size_t>(free[static_cast<std::size_t>(c)])].name);
          }
        }
        std::string joined;
        for (const auto& n : names) joined += (joined.empty() ? "" : ", ") + n;
        out.warnings.push_back(fmt::format("{}: the logs do not tell these apart (a direction of the information "
                                           "matrix {:.1e} times its largest)", joined, lam[k] / lam.maxCoeff()));
      }
      for (std::size_t c = 0; c < free.size(); ++c) {
        if (!collinear[c]) out.ident.push_back(free[c]);
      }
      for (std::size_t c = 0; c < free.size(); ++c) {
        if (collinear[c]) out.note[static_cast<std::size_t>(free[c])] = "collinear with others (rank-deficient Jacobian)";
      }
      const auto ni = static_cast<Eigen::Index>(out.ident.size());
      Eigen::MatrixXd Ji(J.rows(), ni);
      for (Eigen::Index c = 0; c < ni; ++c) Ji.col(c) = J.col(out.ident[static_cast<std::size_t>(c)]);
      out.cov = out.sigma * out.sigma * out.inflation * (Ji.transpose() * Ji).inverse();
    }
    // Which of the free ones the interval identifies.
    std::fill(out.identifiable.begin(), out.identifiable.end(), 0);
    for (std::size_t c = 0; c < out.ident.size(); ++c) {
      const auto ju = static_cast<std::size_t>(out.ident[c]);
      const double se = std::sqrt(std::max(0.0, out.cov(static_cast<Eigen::Index>(c), static_cast<Eigen::Index>(c))));
      out.identifiable[ju] = (std::isfinite(se) && 1.96 * se <= info[ju].scale) ? 1 : 0;
      if (out.identifiable[ju] == 0) {
        out.note[ju] = fmt::format("its 95 % interval (+-{}) is wider than its catalogue magnitude {}",
                                   format_value(1.96 * se), format_value(info[ju].scale));
        out.warnings.push_back(info[ju].name + ": " + out.note[ju]);
      }
    }
    // The local ones go back; a global parameter keeps its fitted value, flagged: every prediction depends on it.
    std::vector<int> lost;
    for (int j : free) {
      if (out.identifiable[static_cast<std::size_t>(j)] == 0 && info[static_cast<std::size_t>(j)].local) lost.push_back(j);
    }
    for (int j = 0; j < np; ++j) {
      const auto ju = static_cast<std::size_t>(j);
      if (out.held[ju] == 0 && std::find(free.begin(), free.end(), j) == free.end()) lost.push_back(j);  // not excited
    }
    if (lost.empty() || pass == 2) break;
    for (int j : lost) {
      const auto ju = static_cast<std::size_t>(j);
      out.held[ju] = 1;
      out.note[ju] += "; held at the robot file's value, the rest fitted again";
      theta[ju] = std::clamp(prob.start[ju], info[ju].lo, info[ju].hi);
    }
  }
  out.value = theta;
  return out;
}

void add_fit_to_result(const FitProblem& prob, const FitOutcome& o, const std::vector<std::optional<double>>& truth,
                       IdentifyResult* res) {
  const auto& info = prob.params;
  for (std::size_t j = 0; j < info.size(); ++j) {
    IdentifiedParameter p;
    p.name = info[j].name;
    p.unit = info[j].unit;
    p.start = prob.start[j];
    p.value = o.value[j];
    p.fitted = o.held[j] == 0;
    p.stderr_value = p.ci_lo = p.ci_hi = kNaN;
    const auto at = std::find(o.ident.begin(), o.ident.end(), static_cast<int>(j));
    if (at != o.ident.end()) {
      const auto c = static_cast<Eigen::Index>(at - o.ident.begin());
      p.stderr_value = std::sqrt(std::max(0.0, o.cov(c, c)));
      p.ci_lo = p.value - 1.96 * p.stderr_value;
      p.ci_hi = p.value + 1.96 * p.stderr_value;
      p.identifiable = o.identifiable[j] != 0;
    }
    p.note = o.note[j];
    if (j < truth.size()) p.truth = truth[j];
    res->parameters.push_back(p);
  }
  // The correlation of the identifiable ones, appended block-diagonally to what *res holds (another model's fit).
  std::vector<Eigen::Index> keep;
  for (std::size_t c = 0; c < o.ident.size(); ++c) {
    if (o.identifiable[static_cast<std::size_t>(o.ident[c])] != 0) {
      keep.push_back(static_cast<Eigen::Index>(c));
      res->correlated_names.push_back(info[static_cast<std::size_t>(o.ident[c])].name);
    }
  }
  const Eigen::Index before = res->correlation.rows();
  const auto nk = static_cast<Eigen::Index>(keep.size());
  Eigen::MatrixXd corr = Eigen::MatrixXd::Zero(before + nk, before + nk);
  if (before > 0) corr.topLeftCorner(before, before) = res->correlation;
  for (Eigen::Index a = 0; a < nk; ++a) {
    for (Eigen::Index b = 0; b < nk; ++b) {
      const auto ia = keep[static_cast<std::size_t>(a)], ib = keep[static_cast<std::size_t>(b)];
      corr(before + a, before + b) = o.cov(ia, ib) / std::sqrt(o.cov(ia, ia) * o.cov(ib, ib));
    }
  }
  res->correlation = corr;
  res->fit_samples += prob.rows;
  res->iterations += o.iterations;
  res->termination = o.termination;
  res->residual_sigma = o.sigma;
  res->inflation = o.inflation;
  res->condition = o.condition;
  res->warnings.insert(res->warnings.end(), o.warnings.begin(), o.warnings.end());
}

SignalValidation validate_signal(const std::string& file, const std::string& signal, const std::string& unit,
                                 const std::vector<double>& y, const std::vector<double>& yhat, std::size_t skip,
                                 std::size_t count) {
  const std::size_t n = count > skip ? count - skip : 0;
  std::vector<double> r;
  r.reserve(n);
  double mean = 0.0;
  for (std::size_t k = skip; k < count; ++k) mean += y[k];
  mean /= static_cast<double>(std::max<std::size_t>(1, n));
  double e2 = 0.0, v2 = 0.0;
  for (std::size_t k = skip; k < count; ++k) {
    r.push_back(y[k] - yhat[k]);
    e2 += r.back() * r.back();
    v2 += (y[k] - mean) * (y[k] - mean);
  }
  SignalValidation sv;
  sv.file = file;
  sv.signal = signal;
  sv.unit = unit;
  sv.samples = n;
  sv.rmse = std::sqrt(e2 / static_cast<double>(std::max<std::size_t>(1, n)));
  sv.fit_pct = v2 > 0.0 ? 100.0 * (1.0 - std::sqrt(e2 / v2)) : kNaN;
  const auto rho = autocorrelation(r, kAutoLags);
  const double band = 2.576 / std::sqrt(static_cast<double>(std::max<std::size_t>(1, r.size())));
  int outside = 0;
  for (double x : rho) {
    sv.max_autocorrelation = std::max(sv.max_autocorrelation, std::abs(x));
    if (std::abs(x) > band) ++outside;
  }
  sv.outside_band_fraction = static_cast<double>(outside) / kAutoLags;
  return sv;
}

}  // namespace softankle::experiment::detail

#include "softankle/experiment/identify.hpp"

#include <ceres/ceres.h>
#include <fmt/format.h>

#include <Eigen/Eigenvalues>
#include <Eigen/LU>
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <memory>
#include <nlohmann/json.hpp>
#include <sstream>
#include <thread>

#include "softankle/config/loader.hpp"
#include "softankle/core/error.hpp"
#include "softankle/experiment/output.hpp"
#include "softankle/experiment/plot.hpp"
#include "softankle/model/valve.hpp"
#include "softankle/runtime/record.hpp"

namespace softankle::experiment {

namespace fs = std::filesystem;

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr int kKnots = 6;       // the robot file's valve table
constexpr int kShared = 15;     // 6 time constants, 6 dead times, full scale, linearity, hysteresis
constexpr double kSkipS = 0.25;  // the start of each log left out of the residuals (the states start from a mean)
constexpr int kAutoLags = 50;

// ---- the parameters --------------------------------------------------------------------------------------------

struct ParamInfo {
  std::string name, unit;
  double lo, hi;   // the fit's bounds
  double scale;    // its catalogue magnitude: an interval wider than this is not an identification
  double step;     // the smallest central-difference step
};

std::vector<ParamInfo> parameter_info() {
  std::vector<ParamInfo> p;
  for (int b = 0; b < kKnots; ++b) {
    p.push_back({fmt::format("valve.time_constant_s[{}]", b), "s", 0.002, 1.0, 0.05, 1e-6});
  }
  for (int b = 0; b < kKnots; ++b) p.push_back({fmt::format("valve.dead_time_s[{}]", b), "s", 0.0, 0.2, 0.03, 1e-6});
  p.push_back({"valve.pressure_at_max_bar", "bar", 4.0, 15.0, 9.0, 1e-6});
  p.push_back({"valve.linearity_fs", "-", -0.05, 0.05, 0.01, 1e-8});
  p.push_back({"valve.hysteresis_fs", "-", -0.05, 0.05, 0.005, 1e-8});
  for (int i = 0; i < 3; ++i) p.push_back({fmt::format("valve.repeat_offset_fs[{}]", i), "-", -0.05, 0.05, 0.005, 1e-8});
  return p;
}

constexpr int kParams = kShared + 3;

// theta (18) <-> the model.
ValveModel apply(const ValveModel& base, const double* shared, const double* offsets) {
  ValveModel m = base;
  for (int b = 0; b < kKnots; ++b) {
    m.valve.time_constant_s[static_cast<std::size_t>(b)] = shared[b];
    m.valve.dead_time_s[static_cast<std::size_t>(b)] = shared[kKnots + b];
  }
  m.valve.time_constant_scale = 1.0;
  m.valve.pressure_at_max_pa = shared[12] * 1e5;
  m.valve.linearity_fs = shared[13];
  m.valve.hysteresis_fs = shared[14];
  m.valve.repeatability_fs = 1.0;  // the offsets are the fit's: never clamped
  for (int i = 0; i < 3; ++i) m.repeat_offset_fs[i] = offsets[i];
  m.accuracy = true;
  return m;
}

std::array<double, kParams> theta_of(const ValveModel& m) {
  std::array<double, kParams> t{};
  for (int b = 0; b < kKnots; ++b) {
    t[static_cast<std::size_t>(b)] = m.valve.time_constant_s[static_cast<std::size_t>(b)] * m.valve.time_constant_scale;
    t[static_cast<std::size_t>(kKnots + b)] = m.valve.dead_time_s[static_cast<std::size_t>(b)];
  }
  t[12] = m.valve.pressure_at_max_pa * 1e-5;
  t[13] = m.valve.linearity_fs;
  t[14] = m.valve.hysteresis_fs;
  for (int i = 0; i < 3; ++i) t[static_cast<std::size_t>(kShared + i)] = m.repeat_offset_fs[i];
  return t;
}

// ---- the predictor ---------------------------------------------------------------------------------------------

// One valve's pressures [bar] for rows [0, count) of a log.
void predict_one(const ValveLog& log, const ValveModel& m, int valve, std::size_t count, double* out) {
  const auto iv = static_cast<std::size_t>(valve);
  const auto& v = m.valve;
  const std::vector<double>& meas = log.pressure_bar[iv];
  const std::size_t n0 = std::min<std::size_t>(20, meas.size());
  double p0 = 0.0;
  for (std::size_t k = 0; k < n0; ++k) p0 += meas[k];
  double p = n0 > 0 ? std::max(0.0, p0 / static_cast<double>(n0)) * 1e5 : 0.0;
  model::DelayLine delay;
  delay.reset(p);
  double last = p;
  int direction = 1;
  const double period = log.period_s;
  const int n = std::max(1, m.substeps);
  const double h = period / n;
  for (std::size_t k = 0; k < count; ++k) {
    out[k] = p * 1e-5;
    double pc = 0.0;
    if (log.vent[k] == 0 && std::isfinite(log.voltage_v[iv][k])) {
      pc = model::valve_pressure_from_voltage(v, log.voltage_v[iv][k]);
      if (m.accuracy) pc = model::valve_regulated_command(v, pc, m.repeat_offset_fs[valve], last, &direction);
    }
    last = pc;  // as the plant keeps it: the regulated command, after the errors
    delay.push(pc);
    for (int s = 0; s < n; ++s) {
      const double d = std::max(0.0, model::valve_dead_time(v, p) / period - static_cast<double>(s) / n);
      const double target = model::valve_target_pressure(v, delay.delayed(d), m.supply_pa);
      const double k1 = model::valve_pressure_rate(v, p, target);
      const double k2 = model::valve_pressure_rate(v, p + 0.5 * h * k1, target);
      const double k3 = model::valve_pressure_rate(v, p + 0.5 * h * k2, target);
      const double k4 = model::valve_pressure_rate(v, p + h * k3, target);
      p = std::max(0.0, p + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4));
    }
  }
}

// ---- the logs ----------------------------------------------------------------------------------------------------

// Each of the fit's residual blocks: one valve over rows [skip, count) of one log.
struct Segment {
  const ValveLog* log;
  int valve;
  std::size_t skip, count;
  std::size_t rows() const { return count > skip ? count - skip : 0; }
};

// The whole fit as one residual block for Ceres: the residuals of every valve of every log, and their Jacobian by
// forward differences with threads over the parameters (each column by one thread, the same arithmetic on any
// number of them: the fit is the same bit for bit on one core or many; Ceres itself runs on one thread).
class ValveFitCost final : public ceres::CostFunction {
 public:
  /// The residuals at theta; with only_valve >= 0 the other valves' rows copied from *same.
  using Residuals = std::function<std::vector<double>(const double* theta, int only_valve, const std::vector<double>* same)>;
  ValveFitCost(int rows, Residuals f, std::array<bool, kParams> held, std::vector<double> steps, int threads)
      : f_(std::move(f)), held_(held), steps_(std::move(steps)), threads_(std::max(1, threads)) {
    set_num_residuals(rows);
    mutable_parameter_block_sizes()->push_back(kParams);
  }
  bool Evaluate(double const* const* p, double* residuals, double** jacobians) const override {
    const std::vector<double> r0 = f_(p[0], -1, nullptr);
    const auto rows = static_cast<std::size_t>(num_residuals());
    for (std::size_t k = 0; k < rows; ++k) {
      if (!std::isfinite(r0[k])) return false;
      residuals[k] = r0[k];
    }
    if (jacobians == nullptr || jacobians[0] == nullptr) return true;
    double* J = jacobians[0];
    bool ok = true;
    std::vector<std::thread> pool;
    std::vector<char> good(kParams, 1);
    for (int t = 0; t < threads_; ++t) {
      pool.emplace_back([&, t] {
        for (int j = t; j < kParams; j += threads_) {
          const auto ju = static_cast<std::size_t>(j);
          if (held_[ju]) {
            for (std::size_t k = 0; k < rows; ++k) J[k * kParams + ju] = 0.0;
            continue;
          }
          std::array<double, kParams> th{};
          std::copy_n(p[0], kParams, th.begin());
          const double h = std::max(steps_[ju], 1e-6 * std::abs(th[ju]));
          th[ju] += h;
          const std::vector<double> r = f_(th.data(), j < kShared ? -1 : j - kShared, &r0);
          for (std::size_t k = 0; k < rows; ++k) {
            const double d = (r[k] - r0[k]) / h;
            if (!std::isfinite(d)) good[ju] = 0;
            J[k * kParams + ju] = d;
          }
        }
      });
    }
    for (auto& th : pool) th.join();
    for (char g : good) ok = ok && g != 0;
    return ok;
  }

 private:
  Residuals f_;
  std::array<bool, kParams> held_;
  std::vector<double> steps_;
  int threads_;
};

struct Truth {
  bool present = false;
  std::array<std::optional<double>, kParams> value{};
};

Truth read_truth(const std::vector<ValveLog>& logs) {
  Truth t;
  bool first = true;
  for (const auto& log : logs) {
    const fs::path summary = fs::path(log.file).parent_path() / "summary.json";
    std::ifstream in(summary);
    if (!in) return {};
    const auto j = nlohmann::json::parse(in, nullptr, false);
    if (j.is_discarded() || !j.contains("truth") || !j["truth"].contains("valve")) return {};
    const auto& v = j["truth"]["valve"];
    std::array<double, kParams> x{};
    try {
      for (int b = 0; b < kKnots; ++b) {
        x[static_cast<std::size_t>(b)] = v.at("time_constant_s").at(static_cast<std::size_t>(b)).get<double>();
        x[static_cast<std::size_t>(kKnots + b)] = v.at("dead_time_s").at(static_cast<std::size_t>(b)).get<double>();
      }
      x[12] = v.at("pressure_at_max_bar").get<double>();
      x[13] = v.at("linearity_fs").get<double>();
      x[14] = v.at("hysteresis_fs").get<double>();
      for (int i = 0; i < 3; ++i) x[static_cast<std::size_t>(kShared + i)] = v.at("repeat_offset_fs").at(static_cast<std::size_t>(i)).get<double>();
    } catch (const nlohmann::json::exception&) {
      return {};
    }
    for (std::size_t k = 0; k < x.size(); ++k) {
      if (first) {
        t.value[k] = x[k];
      } else if (t.value[k] && std::abs(*t.value[k] - x[k]) > 1e-12 * std::max(1.0, std::abs(x[k]))) {
        t.value[k].reset();  // the logs are of robots that differ in this one
      }
    }
    first = false;
  }
  t.present = !first;
  return t;
}

// Autocorrelation of r at lags 1..lags.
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

}  // namespace

// ---- public ------------------------------------------------------------------------------------------------------

ValveLog read_valve_log(const std::string& log_csv) {
  std::vector<std::string> names{"t_s", "vent", "u1_V", "u2_V", "u3_V", "p1_bar", "p2_bar", "p3_bar"};
  const auto cols = runtime::read_log_columns(log_csv, names);
  ValveLog log;
  log.file = log_csv;
  log.t_s = cols[0];
  for (double v : cols[1]) log.vent.push_back(v != 0.0 ? 1 : 0);
  for (std::size_t i = 0; i < 3; ++i) {
    log.voltage_v[i] = cols[2 + i];
    log.pressure_bar[i] = cols[5 + i];
  }
  try {  // the simulated robot's true pressures, when the log has them (a real robot's log has empty cells)
    const auto t = runtime::read_log_columns(log_csv, {"p1_true_bar", "p2_true_bar", "p3_true_bar"});
    if (t[0].size() == log.size()) {
      for (std::size_t i = 0; i < 3; ++i) log.true_pressure_bar[i] = t[i];
    }
  } catch (const Error&) {
  }
  const std::size_t n = log.size();
  if (n < 2) throw Error(Problem{log_csv, "", "", "at least 1 s of a log", 0, "the log has fewer than two rows"});
  // The values a fit can use: finite commands and pressures within the regulators' reach.
  for (std::size_t i = 0; i < 3; ++i) {
    for (std::size_t k = 0; k < n; ++k) {
      const double u = log.voltage_v[i][k], p = log.pressure_bar[i][k];
      if (!(std::isfinite(u) && u >= -1.0 && u <= 20.0)) {
        throw Error(Problem{log_csv, fmt::format("u{}_V", i + 1), fmt::format("{}", u), "a command in [-1, 20] V",
                            static_cast<int>(k + 2)});
      }
      if (!(std::isfinite(p) && p >= -1.0 && p <= 20.0)) {
        throw Error(Problem{log_csv, fmt::format("p{}_bar", i + 1), fmt::format("{}", p), "a pressure in [-1, 20] bar",
                            static_cast<int>(k + 2)});
      }
    }
  }
  std::vector<double> dt(n - 1);
  for (std::size_t k = 1; k < n; ++k) dt[k - 1] = log.t_s[k] - log.t_s[k - 1];
  std::vector<double> sorted = dt;
  std::nth_element(sorted.begin(), sorted.begin() + static_cast<std::ptrdiff_t>(sorted.size() / 2), sorted.end());
  log.period_s = sorted[sorted.size() / 2];
  if (!(log.period_s >= 1e-4 && log.period_s <= 0.02)) {
    throw Error(Problem{log_csv, "t_s", fmt::format("{}", log.period_s), "a period in [0.1, 20] ms", 0,
                        "the log's median period"});
  }
  if (log.t_s.back() - log.t_s.front() < 1.0) {
    throw Error(Problem{log_csv, "t_s", fmt::format("{}", log.t_s.back() - log.t_s.front()), "at least 1 s", 0,
                        "the log is too short to identify from"});
  }
  for (std::size_t k = 0; k < dt.size(); ++k) {
    if (!(dt[k] > 0.0) || dt[k] > 5.0 * log.period_s) {
      throw Error(Problem{log_csv, "t_s", fmt::format("{}", log.t_s[k + 1]), "rows one period apart", static_cast<int>(k + 3),
                          "the log has a gap or goes back in time here (a lost stretch cannot be predicted)"});
    }
  }
  return log;
}

std::array<std::vector<double>, 3> predict_valve_pressures(const ValveLog& log, const ValveModel& m,
                                                           std::size_t count) {
  if (count == 0 || count > log.size()) count = log.size();
  std::array<std::vector<double>, 3> out;
  for (int i = 0; i < 3; ++i) {
    out[static_cast<std::size_t>(i)].resize(count);
    predict_one(log, m, i, count, out[static_cast<std::size_t>(i)].data());
  }
  return out;
}

IdentifyResult identify(const IdentifyRequest& req) {
  if (req.model != "valve") {
    throw Error(Problem{"", "--model", req.model, "valve (the muscle, hysteresis and friction fits are not built yet)"});
  }
  if (req.logs.empty()) throw Error(Problem{"", "LOG", "", "at least one log.csv", 0, "no logs given"});
  if (req.validation_logs.empty() && !(req.holdout_fraction >= 0.1 && req.holdout_fraction <= 0.9)) {
    throw Error(Problem{"", "--holdout", fmt::format("{}", req.holdout_fraction), "a fraction in [0.1, 0.9]"});
  }
  std::vector<ValveLog> fit_logs, val_logs;
  for (const auto& f : req.logs) fit_logs.push_back(read_valve_log(f));
  for (const auto& f : req.validation_logs) val_logs.push_back(read_valve_log(f));

  IdentifyResult res;
  res.model = req.model;
  // The robot file it starts from: given, or the one the first log's run used (its summary.json), or the shipped one.
  std::string robot_file = req.robot_file;
  if (robot_file.empty()) {
    std::ifstream in(fs::path(req.logs.front()).parent_path() / "summary.json");
    if (in) {
      const auto j = nlohmann::json::parse(in, nullptr, false);
      if (!j.is_discarded() && j.contains("robot_file") && j["robot_file"].is_string() &&
          fs::exists(j["robot_file"].get<std::string>())) {
        robot_file = j["robot_file"].get<std::string>();
      }
    }
  }
  if (robot_file.empty()) robot_file = config::config_path("robot.yaml");
  res.robot_file = robot_file;
  const model::RobotParams robot = config::load_robot(robot_file);
  ValveModel base;
  base.valve = robot.valve;
  base.supply_pa = robot.valve.supply_pressure_pa;
  base.substeps = robot.integrator.substeps;
  base.accuracy = true;
  for (auto& log : fit_logs) {
    if (std::abs(log.period_s - robot.integrator.control_period_s) > 1e-6) {
      res.warnings.push_back(fmt::format("{}: its period {:.4g} ms is not the robot file's {:.4g} ms; predicted at the "
                                         "log's", log.file, log.period_s * 1e3, robot.integrator.control_period_s * 1e3));
    }
  }

  // The segments: the fit's rows, and the validation's.
  std::vector<Segment> fit, val;
  for (const auto& log : fit_logs) {
    const auto skip = static_cast<std::size_t>(std::ceil(kSkipS / log.period_s));
    const std::size_t cut = req.validation_logs.empty()
                                ? static_cast<std::size_t>(std::floor(static_cast<double>(log.size()) *
                                                                      (1.0 - req.holdout_fraction)))
                                : log.size();
    for (int i = 0; i < 3; ++i) {
      fit.push_back({&log, i, skip, cut});
      if (req.validation_logs.empty()) val.push_back({&log, i, cut, log.size()});
    }
  }
  for (const auto& log : val_logs) {
    const auto skip = static_cast<std::size_t>(std::ceil(kSkipS / log.period_s));
    for (int i = 0; i < 3; ++i) val.push_back({&log, i, skip, log.size()});
  }
  std::size_t rows = 0;
  for (const auto& s : fit) rows += s.rows();
  res.fit_samples = rows;
  // The Jacobian is dense (18 columns): 3 million rows is about 0.4 GB of it, some 16 minutes of the three valves.
  constexpr std::size_t kMaxRows = 3'000'000;
  if (rows > kMaxRows) {
    throw Error(Problem{"", "LOG", fmt::format("{} samples", rows),
                        fmt::format("at most {} samples to fit (about 16 min of the three valves at 1 kHz)", kMaxRows),
                        0, "the logs are too long to fit at once: give fewer or shorter logs, or --validate some"});
  }
  if (rows < 1000) {
    throw Error(Problem{"", "LOG", fmt::format("{} samples", rows), "at least 1000 samples to fit", 0,
                        "the logs are too short to fit"});
  }

  const auto info = parameter_info();
  const std::array<double, kParams> start = theta_of(base);
  std::array<double, kShared> shared{};
  std::array<double, 3> offsets{};
  std::copy_n(start.begin(), kShared, shared.begin());
  std::copy_n(start.begin() + kShared, 3, offsets.begin());
  for (int k = 0; k < kParams; ++k) {
    double& x = k < kShared ? shared[static_cast<std::size_t>(k)] : offsets[static_cast<std::size_t>(k - kShared)];
    x = std::clamp(x, info[static_cast<std::size_t>(k)].lo, info[static_cast<std::size_t>(k)].hi);
  }
  // The regulators' offsets start from the plateaus (a command held for 0.6 s: the pressure has settled): the mean of
  // measured minus commanded pressure, less the catalogue bow, per valve. A start near them keeps the fit away from
  // the other side of a hysteresis direction's switch (model::valve_regulated_command: a constant command takes the
  // direction of its own error, so the cost jumps where an error changes sign).
  for (int i = 0; i < 3; ++i) {
    double sum = 0.0;
    std::size_t count = 0;
    const ValveModel m0 = apply(base, shared.data(), offsets.data());
    const double fs = model::valve_full_scale(m0.valve);
    for (const auto& log : fit_logs) {
      const auto& u = log.voltage_v[static_cast<std::size_t>(i)];
      const auto hold = static_cast<std::size_t>(std::ceil(0.6 / log.period_s));
      std::size_t since = 0;
      for (std::size_t k = 1; k < log.size(); ++k) {
        since = (u[k] == u[k - 1] && log.vent[k] == 0) ? since + 1 : 0;
        if (since < hold) continue;
        const double pc = model::valve_pressure_from_voltage(m0.valve, u[k]);
        const double bow = m0.valve.linearity_fs * fs * std::sin(3.141592653589793 * std::clamp(pc, 0.0, fs) / fs);
        sum += log.pressure_bar[static_cast<std::size_t>(i)][k] * 1e5 - pc - bow;
        ++count;
      }
    }
    if (count > 0 && fs > 0.0) {
      offsets[static_cast<std::size_t>(i)] = std::clamp(sum / static_cast<double>(count) / fs, -0.05, 0.05);
    }
  }
  const int threads = req.threads > 0 ? req.threads : std::max(1u, std::thread::hardware_concurrency());

  // The Jacobian of every fit residual by finite differences (threads over the parameters): forward for the
  // excitation before the fit, central for the covariance after it.
  // The fit's residuals for (sh, off); with only_valve >= 0, the other valves' rows are taken from *same (a
  // regulator's offset moves its own valve's pressures only).
  auto residual_vector = [&](const std::array<double, kShared>& sh, const std::array<double, 3>& off,
                             const std::vector<Segment>& segs, int only_valve = -1,
                             const std::vector<double>* same = nullptr) {
    std::vector<double> r;
    r.reserve(rows);
    const ValveModel m = apply(base, sh.data(), off.data());
    std::vector<double> pred;
    for (const auto& s : segs) {
      if (only_valve >= 0 && s.valve != only_valve && same != nullptr) {
        r.insert(r.end(), same->begin() + static_cast<std::ptrdiff_t>(r.size()),
                 same->begin() + static_cast<std::ptrdiff_t>(r.size() + s.rows()));
        continue;
      }
      pred.resize(s.count);
      predict_one(*s.log, m, s.valve, s.count, pred.data());
      const auto& y = s.log->pressure_bar[static_cast<std::size_t>(s.valve)];
      for (std::size_t k = s.skip; k < s.count; ++k) r.push_back(y[k] - pred[k]);
    }
    return r;
  };
  auto jacobian = [&](const std::array<double, kShared>& sh, const std::array<double, 3>& off, bool central) {
    const std::vector<double> r0 = central ? std::vector<double>{} : residual_vector(sh, off, fit);
    Eigen::MatrixXd J(static_cast<Eigen::Index>(rows), kParams);
    std::vector<std::thread> pool;
    for (int t = 0; t < threads; ++t) {
      pool.emplace_back([&, t] {
        for (int j = t; j < kParams; j += threads) {
          auto sp = sh, sm = sh;
          auto op = off, om = off;
          const auto& pi = info[static_cast<std::size_t>(j)];
          const double x = j < kShared ? sh[static_cast<std::size_t>(j)] : off[static_cast<std::size_t>(j - kShared)];
          const double hstep = std::max(pi.step, 1e-6 * std::abs(x));
          if (j < kShared) {
            sp[static_cast<std::size_t>(j)] += hstep;
            sm[static_cast<std::size_t>(j)] -= hstep;
          } else {
            op[static_cast<std::size_t>(j - kShared)] += hstep;
            om[static_cast<std::size_t>(j - kShared)] -= hstep;
          }
          const int only = j < kShared ? -1 : j - kShared;
          const auto rp = residual_vector(sp, op, fit, only, central ? nullptr : &r0);
          const auto rm = central ? residual_vector(sm, om, fit) : r0;
          // d(prediction)/d(theta) = -d(residual)/d(theta)
          const double span = central ? 2.0 * hstep : hstep;
          for (std::size_t k = 0; k < rows; ++k) J(static_cast<Eigen::Index>(k), j) = -(rp[k] - rm[k]) / span;
        }
      });
    }
    for (auto& th : pool) th.join();
    return J;
  };

  // 1. What the logs excite: a parameter whose column is (nearly) zero is held at its start value.
  std::array<bool, kParams> held{};
  std::array<std::string, kParams> note{};
  {
    const Eigen::MatrixXd J0 = jacobian(shared, offsets, false);  // forward: only whether a column is zero
    double most = 0.0;
    std::array<double, kParams> s{};
    for (int j = 0; j < kParams; ++j) {
      s[static_cast<std::size_t>(j)] = J0.col(j).norm() * info[static_cast<std::size_t>(j)].scale;
      most = std::max(most, s[static_cast<std::size_t>(j)]);
    }
    for (int j = 0; j < kParams; ++j) {
      if (!(s[static_cast<std::size_t>(j)] > 1e-6 * most)) {
        held[static_cast<std::size_t>(j)] = true;
        note[static_cast<std::size_t>(j)] = j < 2 * kKnots
                                                ? fmt::format("not excited: the pressures never come near {:.0f} bar",
                                                              robot.valve.table_pressure_pa[static_cast<std::size_t>(j % kKnots)] * 1e-5)
                                                : "not excited by these logs";
        res.warnings.push_back(fmt::format("{}: {}; held at the robot file's {}", info[static_cast<std::size_t>(j)].name,
                                           note[static_cast<std::size_t>(j)], format_value(start[static_cast<std::size_t>(j)])));
      }
    }
  }

  // 2. The fit: Levenberg-Marquardt (Ceres), within the bounds, forward differences (ValveFitCost). 3. The covariance. A knot the
  // fit leaves without an identification (not excited at the fitted values, collinear with others, or an interval
  // wider than its catalogue magnitude), and any parameter not excited at the fitted values, goes back to the robot
  // file's value and the rest is fitted again (at most twice): robot.yaml holds no table value the logs did not
  // determine.
  std::vector<int> free, ident;
  Eigen::MatrixXd cov;
  std::array<bool, kParams> identifiable{};
  const std::vector<std::string> excitation_warnings = res.warnings;
  for (int pass = 0;; ++pass) {
    res.warnings = excitation_warnings;
    for (int j = 0; j < kParams; ++j) {
      if (held[static_cast<std::size_t>(j)] && !note[static_cast<std::size_t>(j)].empty() && pass > 0 &&
          note[static_cast<std::size_t>(j)].find("held at") != std::string::npos) {
        res.warnings.push_back(info[static_cast<std::size_t>(j)].name + ": " + note[static_cast<std::size_t>(j)]);
      }
    }
    {
      std::array<double, kParams> theta{};
      std::copy_n(shared.begin(), kShared, theta.begin());
      std::copy_n(offsets.begin(), 3, theta.begin() + kShared);
      std::vector<double> steps;
      for (const auto& pi : info) steps.push_back(pi.step);
      ceres::Problem problem;
      problem.AddResidualBlock(
          new ValveFitCost(static_cast<int>(rows),
                           [&](const double* th, int only_valve, const std::vector<double>* same) {
                             std::array<double, kShared> sh{};
                             std::array<double, 3> off{};
                             std::copy_n(th, kShared, sh.begin());
                             std::copy_n(th + kShared, 3, off.begin());
                             return residual_vector(sh, off, fit, only_valve, same);
                           },
                           held, steps, threads),
          nullptr, theta.data());
      std::vector<int> constant;
      for (int j = 0; j < kParams; ++j) {
        if (held[static_cast<std::size_t>(j)]) constant.push_back(j);
      }
      if (!constant.empty()) problem.SetManifold(theta.data(), new ceres::SubsetManifold(kParams, constant));
      for (int j = 0; j < kParams; ++j) {
        if (held[static_cast<std::size_t>(j)]) continue;
        problem.SetParameterLowerBound(theta.data(), j, info[static_cast<std::size_t>(j)].lo);
        problem.SetParameterUpperBound(theta.data(), j, info[static_cast<std::size_t>(j)].hi);
      }
      struct Progress : ceres::IterationCallback {
        const IdentifyRequest* req;
        ceres::CallbackReturnType operator()(const ceres::IterationSummary& s) override {
          if (req->progress) req->progress(s.iteration, s.cost);
          return ceres::SOLVER_CONTINUE;
        }
      } progress;
      progress.req = &req;
      ceres::Solver::Options o;
      o.linear_solver_type = ceres::DENSE_NORMAL_CHOLESKY;
      o.num_threads = 1;  // the threads are the cost's (ValveFitCost)
      o.max_num_iterations = 60;
      o.function_tolerance = 1e-7;  // of the cost: a change in chi-square of about 0.01, far below one
      o.gradient_tolerance = 1e-14;
      o.parameter_tolerance = 1e-8;
      o.logging_type = ceres::SILENT;
      o.callbacks.push_back(&progress);
      ceres::Solver::Summary summary;
      ceres::Solve(o, &problem, &summary);
      std::copy_n(theta.begin(), kShared, shared.begin());
      std::copy_n(theta.begin() + kShared, 3, offsets.begin());
      res.iterations += static_cast<int>(summary.iterations.size());
      res.termination = ceres::TerminationTypeToString(summary.termination_type);
      if (summary.termination_type == ceres::FAILURE) {
        throw Error(Problem{"", "identify", "", "", 0, "the fit failed: " + summary.message});
      }
      if (summary.termination_type == ceres::NO_CONVERGENCE) {
        res.warnings.push_back(fmt::format("the fit stopped after {} iterations without converging", res.iterations));
      }
    }

    // 3. The covariance: sigma^2 (J'J)^-1 on the identifiable parameters, sigma from the fit's residuals, inflated by
    //    their autocorrelation (model error the noise alone does not explain).
    const std::vector<double> r_fit = residual_vector(shared, offsets, fit);
    const Eigen::MatrixXd J = jacobian(shared, offsets, true);
    free.clear();
    {
      // A parameter excited at the start may not be at the fit's values (a knot the start's pressures reached and the
      // fitted ones do not): without a column it has no interval.
      double most = 0.0;
      for (int j = 0; j < kParams; ++j) most = std::max(most, J.col(j).norm() * info[static_cast<std::size_t>(j)].scale);
      for (int j = 0; j < kParams; ++j) {
        const auto ju = static_cast<std::size_t>(j);
        if (held[ju]) continue;
        if (J.col(j).norm() * info[ju].scale > 1e-6 * most) {
          free.push_back(j);
        } else {
          note[ju] = "not excited at the fitted values";
          res.warnings.push_back(info[ju].name + ": " + note[ju] + "; no interval");
        }
      }
    }
    double rss = 0.0;
    for (double x : r_fit) rss += x * x;
    const double dof = std::max(1.0, static_cast<double>(rows) - static_cast<double>(free.size()));
    res.residual_sigma_bar = std::sqrt(rss / dof);
    {
      double kappa = 1.0;
      std::size_t at = 0;
      for (const auto& s : fit) {
        const std::vector<double> seg(r_fit.begin() + static_cast<std::ptrdiff_t>(at),
                                      r_fit.begin() + static_cast<std::ptrdiff_t>(at + s.rows()));
        at += s.rows();
        const auto rho = autocorrelation(seg, 200);
        double sum = 0.0;
        for (double x : rho) {
          if (x < 0.05) break;
          sum += x;
        }
        kappa = std::max(kappa, 1.0 + 2.0 * sum);
      }
      res.inflation = kappa;
    }
    ident.clear();
    {
      const auto nf = static_cast<Eigen::Index>(free.size());
      Eigen::MatrixXd Jf(J.rows(), nf);
      for (Eigen::Index c = 0; c < nf; ++c) Jf.col(c) = J.col(free[static_cast<std::size_t>(c)]);
      const Eigen::MatrixXd info_m = Jf.transpose() * Jf;
      const Eigen::VectorXd d = info_m.diagonal().cwiseSqrt();
      const Eigen::MatrixXd A = d.cwiseInverse().asDiagonal() * info_m * d.cwiseInverse().asDiagonal();
      Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(A);
      const Eigen::VectorXd lam = eig.eigenvalues();
      res.condition = lam.maxCoeff() / std::max(lam.minCoeff(), 1e-300);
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
        res.warnings.push_back(fmt::format("{}: the logs do not tell these apart (a direction of the information "
                                           "matrix {:.1e} times its largest)", joined, lam[k] / lam.maxCoeff()));
      }
      for (std::size_t c = 0; c < free.size(); ++c) {
        if (!collinear[c]) ident.push_back(free[c]);
      }
      for (std::size_t c = 0; c < free.size(); ++c) {
        if (collinear[c]) note[static_cast<std::size_t>(free[c])] = "collinear with others (rank-deficient Jacobian)";
      }
      const auto ni = static_cast<Eigen::Index>(ident.size());
      Eigen::MatrixXd Ji(J.rows(), ni);
      for (Eigen::Index c = 0; c < ni; ++c) Ji.col(c) = J.col(ident[static_cast<std::size_t>(c)]);
      cov = res.residual_sigma_bar * res.residual_sigma_bar * res.inflation *
            (Ji.transpose() * Ji).inverse();
    }
    // Which of the free ones the interval identifies.
    identifiable.fill(false);
    for (std::size_t c = 0; c < ident.size(); ++c) {
      const auto ju = static_cast<std::size_t>(ident[c]);
      const double se = std::sqrt(std::max(0.0, cov(static_cast<Eigen::Index>(c), static_cast<Eigen::Index>(c))));
      identifiable[ju] = std::isfinite(se) && 1.96 * se <= info[ju].scale;
      if (!identifiable[ju]) {
        note[ju] = fmt::format("its 95 % interval (+-{}) is wider than its catalogue magnitude {}", format_value(1.96 * se),
                               format_value(info[ju].scale));
        res.warnings.push_back(info[ju].name + ": " + note[ju]);
      }
    }
    // The knots (local to a pressure band the logs barely visit) go back; a global parameter (the map, the
    // catalogue errors, the offsets) keeps its fitted value, flagged: every prediction depends on it.
    std::vector<int> lost;
    for (int j : free) {
      if (!identifiable[static_cast<std::size_t>(j)] && j < 2 * kKnots) lost.push_back(j);
    }
    for (int j = 0; j < kParams; ++j) {
      const auto ju = static_cast<std::size_t>(j);
      if (!held[ju] && std::find(free.begin(), free.end(), j) == free.end()) lost.push_back(j);  // not excited
    }
    if (lost.empty() || pass == 2) break;
    for (int j : lost) {
      const auto ju = static_cast<std::size_t>(j);
      held[ju] = true;
      note[ju] += "; held at the robot file's value, the rest fitted again";
      if (j < kShared) {
        shared[ju] = std::clamp(start[ju], info[ju].lo, info[ju].hi);
      } else {
        offsets[ju - kShared] = std::clamp(start[ju], info[ju].lo, info[ju].hi);
      }
    }
  }
  const Truth truth = read_truth(fit_logs);
  res.has_truth = truth.present;
  const std::array<double, kParams> value = [&] {
    std::array<double, kParams> v{};
    std::copy_n(shared.begin(), kShared, v.begin());
    std::copy_n(offsets.begin(), 3, v.begin() + kShared);
    return v;
  }();
  for (int j = 0; j < kParams; ++j) {
    const auto ju = static_cast<std::size_t>(j);
    IdentifiedParameter p;
    p.name = info[ju].name;
    p.unit = info[ju].unit;
    p.start = start[ju];
    p.value = value[ju];
    p.fitted = !held[ju];
    p.stderr_value = p.ci_lo = p.ci_hi = kNaN;
    const auto at = std::find(ident.begin(), ident.end(), j);
    if (at != ident.end()) {
      const auto c = static_cast<Eigen::Index>(at - ident.begin());
      p.stderr_value = std::sqrt(std::max(0.0, cov(c, c)));
      p.ci_lo = p.value - 1.96 * p.stderr_value;
      p.ci_hi = p.value + 1.96 * p.stderr_value;
      p.identifiable = identifiable[ju];
    }
    p.note = note[ju];
    if (truth.present) p.truth = truth.value[ju];
    res.parameters.push_back(p);
  }
  for (int j : ident) {
    if (identifiable[static_cast<std::size_t>(j)]) res.correlated_names.push_back(info[static_cast<std::size_t>(j)].name);
  }
  {
    std::vector<Eigen::Index> keep;
    for (std::size_t c = 0; c < ident.size(); ++c) {
      if (identifiable[static_cast<std::size_t>(ident[c])]) keep.push_back(static_cast<Eigen::Index>(c));
    }
    const auto nk = static_cast<Eigen::Index>(keep.size());
    res.correlation.resize(nk, nk);
    for (Eigen::Index a = 0; a < nk; ++a) {
      for (Eigen::Index b = 0; b < nk; ++b) {
        const auto ia = keep[static_cast<std::size_t>(a)], ib = keep[static_cast<std::size_t>(b)];
        res.correlation(a, b) = cov(ia, ib) / std::sqrt(cov(ia, ia) * cov(ib, ib));
      }
    }
  }
  res.fitted = apply(base, shared.data(), offsets.data());
  res.fitted.valve.repeatability_fs = robot.valve.repeatability_fs;

  // 4. Validation on the rows not fitted.
  res.min_fit_pct = std::numeric_limits<double>::infinity();
  ValveModel fitted = apply(base, shared.data(), offsets.data());
  for (const auto& s : val) {
    if (s.rows() < 100) continue;
    std::vector<double> pred(s.count);
    predict_one(*s.log, fitted, s.valve, s.count, pred.data());
    const auto& y = s.log->pressure_bar[static_cast<std::size_t>(s.valve)];
    std::vector<double> r;
    double mean = 0.0;
    for (std::size_t k = s.skip; k < s.count; ++k) mean += y[k];
    mean /= static_cast<double>(s.rows());
    double e2 = 0.0, v2 = 0.0;
    for (std::size_t k = s.skip; k < s.count; ++k) {
      r.push_back(y[k] - pred[k]);
      e2 += r.back() * r.back();
      v2 += (y[k] - mean) * (y[k] - mean);
    }
    SignalValidation sv;
    sv.file = s.log->file;
    sv.signal = fmt::format("p{}_bar", s.valve + 1);
    sv.samples = s.rows();
    sv.rmse = std::sqrt(e2 / static_cast<double>(s.rows()));
    sv.fit_pct = v2 > 0.0 ? 100.0 * (1.0 - std::sqrt(e2 / v2)) : kNaN;
    const auto rho = autocorrelation(r, kAutoLags);
    const double band = 2.576 / std::sqrt(static_cast<double>(r.size()));
    int outside = 0;
    for (double x : rho) {
      sv.max_autocorrelation = std::max(sv.max_autocorrelation, std::abs(x));
      if (std::abs(x) > band) ++outside;
    }
    sv.outside_band_fraction = static_cast<double>(outside) / kAutoLags;
    if (std::isfinite(sv.fit_pct)) res.min_fit_pct = std::min(res.min_fit_pct, sv.fit_pct);
    res.validation.push_back(sv);
  }
  if (res.validation.empty()) {
    res.min_fit_pct = kNaN;
    res.warnings.push_back("no validation data (fewer than 100 rows held out)");
  }
  return res;
}

std::string identification_json(const IdentifyResult& r) {
  auto num = [](double x) { return std::isfinite(x) ? nlohmann::json(x) : nlohmann::json(nullptr); };
  nlohmann::json j;
  j["model"] = r.model;
  j["robot_file"] = r.robot_file;
  j["parameters"] = nlohmann::json::object();
  for (const auto& p : r.parameters) {
    nlohmann::json q{{"value", p.value},
                     {"start", p.start},
                     {"unit", p.unit},
                     {"stderr", num(p.stderr_value)},
                     {"ci95", {num(p.ci_lo), num(p.ci_hi)}},
                     {"identifiable", p.identifiable},
                     {"fitted", p.fitted}};
    if (!p.note.empty()) q["note"] = p.note;
    if (p.truth) q["truth"] = *p.truth;
    j["parameters"][p.name] = q;
  }
  j["correlation"] = {{"names", r.correlated_names}, {"matrix", nlohmann::json::array()}};
  for (Eigen::Index a = 0; a < r.correlation.rows(); ++a) {
    nlohmann::json row = nlohmann::json::array();
    for (Eigen::Index b = 0; b < r.correlation.cols(); ++b) row.push_back(r.correlation(a, b));
    j["correlation"]["matrix"].push_back(row);
  }
  nlohmann::json signals = nlohmann::json::array();
  for (const auto& s : r.validation) {
    signals.push_back({{"file", s.file},
                       {"signal", s.signal},
                       {"samples", s.samples},
                       {"rmse_bar", s.rmse},
                       {"fit_pct", num(s.fit_pct)},
                       {"max_autocorrelation", s.max_autocorrelation},
                       {"outside_99_band_fraction", s.outside_band_fraction}});
  }
  j["validation"] = {{"signals", signals}, {"min_fit_pct", num(r.min_fit_pct)}, {"lags", kAutoLags}};
  j["fit"] = {{"samples", r.fit_samples},
              {"iterations", r.iterations},
              {"termination", r.termination},
              {"residual_sigma_bar", r.residual_sigma_bar},
              {"autocorrelation_inflation", r.inflation},
              {"condition", r.condition}};
  j["warnings"] = r.warnings;
  return j.dump(2) + "\n";
}

namespace {

// The robot file's text with the valve section's fitted values in place of its own (comments kept).
std::string robot_text_with(const std::string& text, const ValveModel& m) {
  auto list = [](const auto& a, double scale) {
    std::string s = "[";
    for (std::size_t k = 0; k < a.size(); ++k) s += (k ? ", " : "") + fmt::format("{:.6g}", a[k] * scale);
    return s + "]";
  };
  const auto& v = m.valve;
  double rep = v.repeatability_fs;
  for (int i = 0; i < 3; ++i) rep = std::max(rep, std::abs(m.repeat_offset_fs[i]));
  const std::vector<std::pair<std::string, std::string>> values{
      {"time_constant_s", list(v.time_constant_s, v.time_constant_scale)},
      {"dead_time_s", list(v.dead_time_s, 1.0)},
      {"pressure_at_max_bar", fmt::format("{:.6g}", v.pressure_at_max_pa * 1e-5)},
      {"time_constant_scale", "1.0"},
      {"linearity_fs", fmt::format("{:.6g}", v.linearity_fs)},
      {"hysteresis_fs", fmt::format("{:.6g}", std::abs(v.hysteresis_fs))},
      {"repeatability_fs", fmt::format("{:.6g}", rep)}};
  std::istringstream in(text);
  std::string line, out;
  bool in_valve = false;
  std::size_t replaced = 0;
  while (std::getline(in, line)) {
    if (!line.empty() && line[0] != ' ' && line[0] != '#') in_valve = line.rfind("valve:", 0) == 0;
    // "  key: value  # comment": an indented key of the valve section gets the fitted value, its comment kept.
    const std::size_t indent = line.find_first_not_of(' ');
    const std::size_t colon = line.find(':');
    if (in_valve && indent != std::string::npos && indent > 0 && colon != std::string::npos && colon > indent) {
      const std::string key = line.substr(indent, colon - indent);
      const std::size_t hash = line.find('#', colon);
      for (const auto& [k, val] : values) {
        if (key == k) {
          line = line.substr(0, colon + 1) + " " + val + (hash != std::string::npos ? "  " + line.substr(hash) : "");
          ++replaced;
        }
      }
    }
    out += line + "\n";
  }
  if (replaced != values.size()) {
    throw Error(Problem{"", "valve", "", "a robot file with every valve key", 0,
                        fmt::format("found {} of the {} valve keys to write", replaced, values.size())});
  }
  return out;
}

}  // namespace

IdentifyFiles write_identification(const IdentifyResult& r, const std::string& out_dir, bool overwrite) {
  prepare_output_dir(out_dir, {"identification.json", "report.md", "robot.yaml", "truth.yaml", "valve.png", "valve-validation.dat"},
                     overwrite);
  const fs::path dir(out_dir);
  IdentifyFiles files;
  files.json = (dir / "identification.json").string();
  files.report = (dir / "report.md").string();
  files.robot = (dir / "robot.yaml").string();
  files.truth = (dir / "truth.yaml").string();
  files.figure = (dir / "valve.png").string();
  write_file(files.json, identification_json(r));

  // robot.yaml: the file it started from, with the fitted valve; loaded back to check it is what was fitted.
  std::ifstream in(r.robot_file);
  if (!in) throw Error(Problem{r.robot_file, "", "", "", 0, "cannot read the robot file"});
  std::stringstream ss;
  ss << in.rdbuf();
  std::string robot = "# The robot file " + r.robot_file + " with the valve fitted by `softankle identify` (" +
                      "identification.json beside it). The regulators' own offsets (fraction of full scale): " +
                      fmt::format("{:.5f}, {:.5f}, {:.5f}", r.fitted.repeat_offset_fs[0], r.fitted.repeat_offset_fs[1],
                                  r.fitted.repeat_offset_fs[2]) +
                      "; the plant draws its offsets within repeatability_fs.\n" + robot_text_with(ss.str(), r.fitted);
  write_file(files.robot, robot);
  const model::RobotParams back = config::load_robot(files.robot);
  for (std::size_t b = 0; b < back.valve.time_constant_s.size(); ++b) {
    if (std::abs(back.valve.time_constant_s[b] - r.fitted.valve.time_constant_s[b]) > 1e-5 * r.fitted.valve.time_constant_s[b]) {
      throw Error(Problem{files.robot, "valve.time_constant_s", "", "", 0, "the written file does not load as fitted"});
    }
  }
  write_file(files.truth,
             "# The simulated robot is the identified one (robot.yaml beside this file): no offsets from it.\n"
             "mass_scale: 1.0\nmuscle_force_scale: 1.0\nvalve_time_constant_scale: 1.0\n"
             "com_offset_mm: [0.0, 0.0, 0.0]\nmuscle_spread: 0.0\nunmodelled_effects: true\n");
  (void)config::load_truth(files.truth);

  // report.md
  std::string md = fmt::format("# Identification: {}\n\nStarted from `{}`; {} samples fitted in {} iterations ({}); "
                               "residual sigma {:.4g} bar, autocorrelation inflation {:.3g}, condition {:.3g}.\n\n",
                               r.model, r.robot_file, r.fit_samples, r.iterations, r.termination, r.residual_sigma_bar,
                               r.inflation, r.condition);
  md += "| parameter | start | value | stderr | 95 % interval | identifiable |" + std::string(r.has_truth ? " truth |" : "") +
        "\n|---|---|---|---|---|---|" + (r.has_truth ? "---|" : "") + "\n";
  for (const auto& p : r.parameters) {
    md += fmt::format("| `{}` [{}] | {} | {} | {} | {} | {} |", p.name, p.unit, format_value(p.start), format_value(p.value),
                      format_value(p.stderr_value),
                      std::isfinite(p.ci_lo) ? "[" + format_value(p.ci_lo) + ", " + format_value(p.ci_hi) + "]" : "—",
                      p.identifiable ? "yes" : (p.note.empty() ? "no" : "no: " + p.note));
    if (r.has_truth) md += " " + (p.truth ? format_value(*p.truth) : "—") + " |";
    md += "\n";
  }
  md += "\n## Validation (data not used for the fit)\n\n| log | signal | samples | RMSE [bar] | fit [%] | max residual "
        "autocorrelation (lags 1-50) | lags outside the 99 % band |\n|---|---|---|---|---|---|---|\n";
  for (const auto& s : r.validation) {
    md += fmt::format("| `{}` | {} | {} | {:.4g} | {:.2f} | {:.3f} | {:.0f} % |\n", s.file, s.signal, s.samples, s.rmse,
                      s.fit_pct, s.max_autocorrelation, 100.0 * s.outside_band_fraction);
  }
  if (!r.warnings.empty()) {
    md += "\n## Warnings\n\n";
    for (const auto& w : r.warnings) md += "- " + w + "\n";
  }
  md += "\n![measured and predicted pressures on validation data](valve.png)\n";
  write_file(files.report, md);

  // valve.png: the first validation log's stretch, measured against predicted, and the residuals.
  if (!r.validation.empty()) {
    const ValveLog log = read_valve_log(r.validation.front().file);
    const auto pred = predict_valve_pressures(log, r.fitted);
    std::string dat;
    for (std::size_t k = 0; k < log.size(); k += 2) {
      dat += fmt::format("{:.4f}", log.t_s[k]);
      for (std::size_t i = 0; i < 3; ++i) dat += fmt::format(" {:.5f} {:.5f}", log.pressure_bar[i][k], pred[i][k]);
      dat += "\n";
    }
    const std::string data = (dir / "valve-validation.dat").string();
    write_file(data, dat);
    const std::string q = gnuplot_quote(data);
    std::string script = "set terminal pngcairo size 1100,750 font 'sans,10'\nset output " + gnuplot_quote(files.figure) +
                         "\nset multiplot layout 2,1 title " + gnuplot_quote("valve model on " + log.file) +
                         "\nset grid\nset ylabel 'pressure [bar]'\nset key outside right\nplot ";
    for (int i = 0; i < 3; ++i) {
      script += fmt::format("{}{} using 1:{} with lines lw 1 lc rgb '{}' title 'p{} measured', {} using 1:{} with lines "
                            "dt 2 lw 1.5 lc rgb 'black' title 'p{} predicted'",
                            i ? ", " : "", q, 2 + 2 * i, kSeriesColour[static_cast<std::size_t>(i)], i + 1, q, 3 + 2 * i,
                            i + 1);
    }
    script += "\nset xlabel 'time [s]'\nset ylabel 'residual [bar]'\nplot ";
    for (int i = 0; i < 3; ++i) {
      script += fmt::format("{}{} using 1:(${}-${}) with lines lw 1 lc rgb '{}' title 'p{}'", i ? ", " : "", q, 2 + 2 * i,
                            3 + 2 * i, kSeriesColour[static_cast<std::size_t>(i)], i + 1);
    }
    script += "\nunset multiplot\n";
    std::string err;
    if (!run_gnuplot(script, &err)) throw Error(Problem{files.figure, "", "", "", 0, "the figure failed: " + err});
  }
  return files;
}

}  // namespace softankle::experiment

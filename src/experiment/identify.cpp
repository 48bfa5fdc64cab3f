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
#include "softankle/model/muscle.hpp"
#include "softankle/model/valve.hpp"
#include "softankle/runtime/record.hpp"
#include "identify_fit.hpp"

namespace softankle::experiment {

namespace fs = std::filesystem;
using namespace detail;  // the fit engine (identify_fit.hpp)

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr int kKnots = 6;       // the robot file's valve table
constexpr int kShared = 15;     // 6 time constants, 6 dead times, full scale, linearity, hysteresis
constexpr double kSkipS = 0.25;  // the start of each log left out of the residuals (the states start from a mean)

// ---- the parameters --------------------------------------------------------------------------------------------

std::vector<FitParameter> parameter_info() {
  std::vector<FitParameter> p;
  for (int b = 0; b < kKnots; ++b) {
    p.push_back({fmt::format("valve.time_constant_s[{}]", b), "s", 0.002, 1.0, 0.05, 1e-6, -1, true, ""});
  }
  for (int b = 0; b < kKnots; ++b) {
    p.push_back({fmt::format("valve.dead_time_s[{}]", b), "s", 0.0, 0.2, 0.03, 1e-6, -1, true, ""});
  }
  p.push_back({"valve.pressure_at_max_bar", "bar", 4.0, 15.0, 9.0, 1e-6, -1, false, ""});
  p.push_back({"valve.linearity_fs", "-", -0.05, 0.05, 0.01, 1e-8, -1, false, ""});
  p.push_back({"valve.hysteresis_fs", "-", 0.0, 0.05, 0.005, 1e-8, -1, false, ""});  // the play's width
  for (int i = 0; i < 3; ++i) {
    p.push_back({fmt::format("valve.repeat_offset_fs[{}]", i), "-", -0.05, 0.05, 0.005, 1e-8, i, false, ""});  // its valve only
  }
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
  double play = p;  // as the plant starts its regulators: settled at the starting pressure
  const double period = log.period_s;
  const int n = std::max(1, m.substeps);
  const double h = period / n;
  for (std::size_t k = 0; k < count; ++k) {
    out[k] = p * 1e-5;
    double pc = 0.0;
    if (log.vent[k] == 0 && std::isfinite(log.voltage_v[iv][k])) {
      pc = model::valve_pressure_from_voltage(v, log.voltage_v[iv][k]);
      if (m.accuracy) pc = model::valve_regulated_command(v, pc, m.repeat_offset_fs[valve], &play);
    } else if (m.accuracy) {
      model::valve_regulated_command(v, 0.0, m.repeat_offset_fs[valve], &play);  // vented: as the plant's regulator
    }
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
  log.period_s = check_log_timing(log_csv, log.t_s);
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

namespace detail {

std::string identify_robot_file(const IdentifyRequest& req) {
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
  return robot_file;
}

void identify_valve(const IdentifyRequest& req, const model::RobotParams& robot, IdentifyResult* out) {
  IdentifyResult& res = *out;
  std::vector<ValveLog> fit_logs, val_logs;
  for (const auto& f : req.logs) fit_logs.push_back(read_valve_log(f));
  for (const auto& f : req.validation_logs) val_logs.push_back(read_valve_log(f));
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
  check_fit_rows(rows, "the three valves");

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
  // measured minus commanded pressure, less the catalogue bow, per valve. A start near them puts the fit on the
  // right side of each plateau's hysteresis (model::valve_regulated_command's play: a plateau approached from below
  // sits half a band under its command, from above half a band over it) from its first iteration.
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

  // The fit's residuals for theta; with only_valve >= 0, the other valves' rows are taken from *same (a regulator's
  // offset moves its own valve's pressures only).
  FitProblem prob;
  prob.params = info;
  prob.start.assign(start.begin(), start.end());
  prob.initial.assign(shared.begin(), shared.end());
  prob.initial.insert(prob.initial.end(), offsets.begin(), offsets.end());
  prob.rows = rows;
  for (const auto& s : fit) prob.segment_rows.push_back(s.rows());
  prob.threads = req.threads > 0 ? req.threads : static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  prob.progress = req.progress;
  prob.residuals = [&](const std::vector<double>& th, int only_valve, const std::vector<double>* same) {
    std::vector<double> r;
    r.reserve(rows);
    const ValveModel m = apply(base, th.data(), th.data() + kShared);
    std::vector<double> pred;
    for (const auto& s : fit) {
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
  prob.not_excited = [&](int j) {
    return j < 2 * kKnots ? fmt::format("not excited: the pressures never come near {:.0f} bar",
                                        robot.valve.table_pressure_pa[static_cast<std::size_t>(j % kKnots)] * 1e-5)
                          : std::string("not excited by these logs");
  };
  const FitOutcome o = fit_least_squares(prob);
  const Truth truth = read_truth(fit_logs);
  res.has_truth = res.has_truth || truth.present;
  std::vector<std::optional<double>> tv;
  if (truth.present) tv.assign(truth.value.begin(), truth.value.end());
  add_fit_to_result(prob, o, tv, &res);
  res.residual_unit = "bar";
  res.has_valve = true;
  res.fitted = apply(base, o.value.data(), o.value.data() + kShared);
  res.fitted.valve.repeatability_fs = robot.valve.repeatability_fs;

  // 4. Validation on the rows not fitted.
  const ValveModel fitted = apply(base, o.value.data(), o.value.data() + kShared);
  for (const auto& s : val) {
    if (s.rows() < 100) continue;
    std::vector<double> pred(s.count);
    predict_one(*s.log, fitted, s.valve, s.count, pred.data());
    res.validation.push_back(validate_signal(s.log->file, fmt::format("p{}_bar", s.valve + 1), "bar",
                                             s.log->pressure_bar[static_cast<std::size_t>(s.valve)], pred, s.skip,
                                             s.count));
  }
}

void check_fit_rows(std::size_t rows, const char* what, std::size_t least) {
  // The Jacobian is dense (up to 18 columns): 3 million rows is about 0.4 GB of it.
  constexpr std::size_t kMaxRows = 3'000'000;
  if (rows > kMaxRows) {
    throw Error(Problem{"", "LOG", fmt::format("{} samples", rows),
                        fmt::format("at most {} samples to fit (about 16 min of {} at 1 kHz)", kMaxRows, what), 0,
                        "the logs are too long to fit at once: give fewer or shorter logs, or --validate some"});
  }
  if (rows < least) {
    throw Error(Problem{"", "LOG", fmt::format("{} samples", rows), fmt::format("at least {} samples to fit", least), 0,
                        "the logs are too short to fit"});
  }
}

}  // namespace detail

IdentifyResult identify(const IdentifyRequest& req) {
  // "valve", "all", or a comma list of the platform's models.
  bool valve = req.model == "valve" || req.model == "all", mech = req.model == "all";
  if (!valve) {
    std::size_t at = 0;
    while (at <= req.model.size()) {
      const std::size_t comma = std::min(req.model.find(',', at), req.model.size());
      const std::string part = req.model.substr(at, comma - at);
      mech = part == "muscle" || part == "hysteresis" || part == "friction";
      if (!mech) break;
      at = comma + 1;
    }
  }
  if (!valve && !mech) {
    throw Error(Problem{"", "--model", req.model, "valve, muscle, hysteresis, friction (or a comma list of these "
                                                  "three) or all"});
  }
  if (req.logs.empty()) throw Error(Problem{"", "LOG", "", "at least one log.csv", 0, "no logs given"});
  if (req.validation_logs.empty() && !(req.holdout_fraction >= 0.1 && req.holdout_fraction <= 0.9)) {
    throw Error(Problem{"", "--holdout", fmt::format("{}", req.holdout_fraction), "a fraction in [0.1, 0.9]"});
  }
  IdentifyResult res;
  res.model = req.model;
  res.robot_file = detail::identify_robot_file(req);
  const model::RobotParams robot = config::load_robot(res.robot_file);
  if (valve) detail::identify_valve(req, robot, &res);
  if (mech) detail::identify_mechanics(req, robot, &res);
  res.min_fit_pct = std::numeric_limits<double>::infinity();
  for (const auto& sv : res.validation) {
    if (std::isfinite(sv.fit_pct)) res.min_fit_pct = std::min(res.min_fit_pct, sv.fit_pct);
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
                       {"unit", s.unit},
                       {"rmse", s.rmse},
                       {s.unit == "bar" ? "rmse_bar" : "rmse_deg", s.rmse},
                       {"fit_pct", num(s.fit_pct)},
                       {"max_autocorrelation", s.max_autocorrelation},
                       {"outside_99_band_fraction", s.outside_band_fraction}});
  }
  j["validation"] = {{"signals", signals}, {"min_fit_pct", num(r.min_fit_pct)}, {"lags", kAutoLags}};
  j["fit"] = {{"samples", r.fit_samples},
              {"iterations", r.iterations},
              {"termination", r.termination},
              {"residual_sigma", r.residual_sigma},
              {"residual_unit", r.residual_unit},
              {"autocorrelation_inflation", r.inflation},
              {"condition", r.condition}};
  if (r.has_valve && r.residual_unit == "bar") j["fit"]["residual_sigma_bar"] = r.residual_sigma;
  if (!r.laws.empty()) {
    j["laws"] = nlohmann::json::array();
    for (const auto& l : r.laws) {
      j["laws"].push_back({{"law", l.law}, {"samples", l.samples}, {"parameters", l.parameters}, {"rss_deg2", l.rss},
                           {"aic", l.aic}, {"chosen", l.chosen}});
    }
  }
  j["warnings"] = r.warnings;
  return j.dump(2) + "\n";
}

namespace {

struct KeyValue {
  std::string section, key, value;  ///< section: the dotted path of the mappings the key is in ("": a top-level key)
};

std::string list_text(const double* a, std::size_t n, double scale) {
  std::string s = "[";
  for (std::size_t k = 0; k < n; ++k) s += (k ? ", " : "") + fmt::format("{:.6g}", a[k] * scale);
  return s + "]";
}

// The robot file's text with the given keys' values in place of its own, comments kept: "  key: value  # comment"
// (a section's key is indented by two, a top-level one not at all); a key whose value was a block ("- [...]" lines
// below it) gets the flow form and loses the block.
std::string robot_text_with(const std::string& text, const std::vector<KeyValue>& values) {
  std::istringstream in(text);
  std::string line, out;
  std::vector<std::pair<std::size_t, std::string>> parents;  // the open mappings: (indent, key)
  std::size_t replaced = 0;
  std::size_t block_indent = std::string::npos;  // dropping the block under a replaced key
  while (std::getline(in, line)) {
    const std::size_t indent = line.find_first_not_of(' ');
    if (block_indent != std::string::npos) {
      if (indent != std::string::npos && indent > block_indent && line.compare(indent, 2, "- ") == 0) continue;
      block_indent = std::string::npos;
    }
    const std::size_t colon = line.find(':');
    if (indent != std::string::npos && line[indent] != '#' && line.compare(indent, 2, "- ") != 0 &&
        colon != std::string::npos && colon > indent) {
      while (!parents.empty() && parents.back().first >= indent) parents.pop_back();
      std::string section;  // the dotted path of the mappings this key is in ("" at the top)
      for (const auto& [ind, k] : parents) section += (section.empty() ? "" : ".") + k;
      const std::string key = line.substr(indent, colon - indent);
      for (const auto& kv : values) {
        if (kv.key != key || kv.section != section) continue;
        const std::size_t hash = line.find('#', colon);
        line = line.substr(0, colon + 1) + " " + kv.value + (hash != std::string::npos ? "  " + line.substr(hash) : "");
        block_indent = indent;
        ++replaced;
      }
      parents.emplace_back(indent, key);
    }
    out += line + "\n";
  }
  if (replaced != values.size()) {
    throw Error(Problem{"", "robot file", "", "a robot file with every key identify writes", 0,
                        fmt::format("found {} of the {} keys to write", replaced, values.size())});
  }
  return out;
}

std::vector<KeyValue> valve_values(const ValveModel& m) {
  const auto& v = m.valve;
  double rep = v.repeatability_fs;
  for (int i = 0; i < 3; ++i) rep = std::max(rep, std::abs(m.repeat_offset_fs[i]));
  const double scale = v.time_constant_scale;
  return {{"valve", "time_constant_s", list_text(v.time_constant_s.data(), v.time_constant_s.size(), scale)},
          {"valve", "dead_time_s", list_text(v.dead_time_s.data(), v.dead_time_s.size(), 1.0)},
          {"valve", "pressure_at_max_bar", fmt::format("{:.6g}", v.pressure_at_max_pa * 1e-5)},
          {"valve", "time_constant_scale", "1.0"},
          {"valve", "linearity_fs", fmt::format("{:.6g}", v.linearity_fs)},
          {"valve", "hysteresis_fs", fmt::format("{:.6g}", std::abs(v.hysteresis_fs))},
          {"valve", "repeatability_fs", fmt::format("{:.6g}", rep)}};
}

std::vector<KeyValue> mechanics_values(const MechanicsModel& m) {
  const auto& r = m.robot;
  const auto& e = r.effects;
  const Mat3& I = r.body.inertia_O;
  std::string inertia = "[";
  for (int i = 0; i < 3; ++i) {
    inertia += fmt::format("{}[{:.6g}, {:.6g}, {:.6g}]", i ? ", " : "", I(i, 0), I(i, 1), I(i, 2));
  }
  inertia += "]";
  const double com_m[3] = {r.body.com.x(), r.body.com.y(), r.body.com.z()};
  const double coulomb[2] = {e.joint_coulomb[0], e.joint_coulomb[1]};
  const double viscous[2] = {e.joint_viscous[0], e.joint_viscous[1]};
  auto on = [](bool b) { return std::string(b ? "true" : "false"); };
  std::vector<KeyValue> v = {{"", "muscle_force_scale", list_text(r.muscle_force_scale.data(), 3, 1.0)},
          {"muscle", "model", model::to_string(r.muscle.kind)},
          {"body", "mass_kg", fmt::format("{:.6g}", r.body.mass_kg)},
          {"body", "com_mm", list_text(com_m, 3, 1e3)},
          {"body", "inertia_kg_m2", inertia},
          {"effects", "hysteresis", on(e.hysteresis)},
          {"effects", "hysteresis_band", fmt::format("{:.6g}", e.hysteresis_band)},
          {"effects", "hysteresis_width", fmt::format("{:.6g}", e.hysteresis_width)},
          {"effects", "muscle_damping", on(e.muscle_damping)},
          {"effects", "muscle_damping_ns_per_m", fmt::format("{:.6g}", e.muscle_damping_ns_per_m)},
          {"effects", "pulley_friction", on(e.pulley_friction)},
          {"effects", "pulley_mu", fmt::format("{:.6g}", e.pulley_mu)},
          {"effects", "joint_friction", on(e.joint_friction)},
          {"effects", "joint_viscous_nms_per_rad", list_text(viscous, 2, 1.0)},
          {"effects", "joint_coulomb_nm", list_text(coulomb, 2, 1.0)}};
  // The fitted law's shape (identify_mechanics.cpp's law_parameters).
  switch (r.muscle.kind) {
    case model::MuscleModelKind::kSarosi:
      v.push_back({"muscle.sarosi", "d", fmt::format("{:.8g}", r.muscle.sarosi.d)});
      break;
    case model::MuscleModelKind::kTonduLopez:
      v.push_back({"muscle.tondu_lopez", "alpha0_deg", fmt::format("{:.8g}", rad2deg(r.muscle.tondu.alpha0_rad))});
      v.push_back({"muscle.tondu_lopez", "k", fmt::format("{:.8g}", r.muscle.tondu.k)});
      break;
    case model::MuscleModelKind::kChouHannaford:
      v.push_back({"muscle.chou_hannaford", "thread_length_mm", fmt::format("{:.8g}", r.muscle.chou.thread_length_m * 1e3)});
      break;
  }
  return v;
}

// A figure of measured against predicted signals on one validation log, and the residuals: `columns` pairs of
// (measured, predicted) per row of `t`.
void draw_validation(const std::string& figure, const std::string& data, const std::string& title,
                     const std::string& ylabel, const std::string& residual_label, const std::vector<std::string>& names,
                     const std::vector<double>& t, const std::vector<const std::vector<double>*>& measured,
                     const std::vector<const std::vector<double>*>& predicted) {
  std::string dat;
  for (std::size_t k = 0; k < t.size(); k += 2) {
    dat += fmt::format("{:.4f}", t[k]);
    for (std::size_t i = 0; i < names.size(); ++i) dat += fmt::format(" {:.5f} {:.5f}", (*measured[i])[k], (*predicted[i])[k]);
    dat += "\n";
  }
  write_file(data, dat);
  const std::string q = gnuplot_quote(data);
  std::string script = "set terminal pngcairo size 1100,750 font 'sans,10'\nset output " + gnuplot_quote(figure) +
                       "\nset multiplot layout 2,1 title " + gnuplot_quote(title) +
                       "\nset grid\nset ylabel " + gnuplot_quote(ylabel) + "\nset key outside right\nplot ";
  for (std::size_t i = 0; i < names.size(); ++i) {
    script += fmt::format("{}{} using 1:{} with lines lw 1 lc rgb '{}' title '{} measured', {} using 1:{} with lines "
                          "dt 2 lw 1.5 lc rgb 'black' title '{} predicted'",
                          i ? ", " : "", q, 2 + 2 * i, kSeriesColour[i], names[i], q, 3 + 2 * i, names[i]);
  }
  script += "\nset xlabel 'time [s]'\nset ylabel " + gnuplot_quote(residual_label) + "\nplot ";
  for (std::size_t i = 0; i < names.size(); ++i) {
    script += fmt::format("{}{} using 1:(${}-${}) with lines lw 1 lc rgb '{}' title '{}'", i ? ", " : "", q, 2 + 2 * i,
                          3 + 2 * i, kSeriesColour[i], names[i]);
  }
  script += "\nunset multiplot\n";
  std::string err;
  if (!run_gnuplot(script, &err)) throw Error(Problem{figure, "", "", "", 0, "the figure failed: " + err});
}

}  // namespace

IdentifyFiles write_identification(const IdentifyResult& r, const std::string& out_dir, bool overwrite) {
  prepare_output_dir(out_dir, {"identification.json", "report.md", "robot.yaml", "truth.yaml", "valve.png",
                               "valve-validation.dat", "platform.png", "platform-validation.dat"},
                     overwrite);
  const fs::path dir(out_dir);
  IdentifyFiles files;
  files.json = (dir / "identification.json").string();
  files.report = (dir / "report.md").string();
  files.robot = (dir / "robot.yaml").string();
  files.truth = (dir / "truth.yaml").string();
  if (r.has_valve) files.figure = (dir / "valve.png").string();
  if (r.has_mechanics) files.platform_figure = (dir / "platform.png").string();
  write_file(files.json, identification_json(r));

  // robot.yaml: the file it started from, with the fitted values; loaded back to check it is what was fitted.
  std::ifstream in(r.robot_file);
  if (!in) throw Error(Problem{r.robot_file, "", "", "", 0, "cannot read the robot file"});
  std::stringstream ss;
  ss << in.rdbuf();
  std::vector<KeyValue> values;
  std::string header = "# The robot file " + r.robot_file + " with the " +
                       (r.has_valve && r.has_mechanics ? "valve and the platform" : r.has_valve ? "valve" : "platform") +
                       " fitted by `softankle identify` (identification.json beside it).";
  if (r.has_valve) {
    values = valve_values(r.fitted);
    header += " The regulators' own offsets (fraction of full scale): " +
              fmt::format("{:.5f}, {:.5f}, {:.5f}", r.fitted.repeat_offset_fs[0], r.fitted.repeat_offset_fs[1],
                          r.fitted.repeat_offset_fs[2]) +
              "; the plant draws its offsets within repeatability_fs.";
  }
  if (r.has_mechanics) {
    const auto m = mechanics_values(r.mechanics);
    values.insert(values.end(), m.begin(), m.end());
  }
  write_file(files.robot, header + "\n" + robot_text_with(ss.str(), values));
  const model::RobotParams back = config::load_robot(files.robot);
  if (r.has_valve) {
    for (std::size_t b = 0; b < back.valve.time_constant_s.size(); ++b) {
      if (std::abs(back.valve.time_constant_s[b] - r.fitted.valve.time_constant_s[b]) > 1e-5 * r.fitted.valve.time_constant_s[b]) {
        throw Error(Problem{files.robot, "valve.time_constant_s", "", "", 0, "the written file does not load as fitted"});
      }
    }
  }
  if (r.has_mechanics) {
    for (std::size_t i = 0; i < 3; ++i) {
      if (std::abs(back.muscle_force_scale[i] - r.mechanics.robot.muscle_force_scale[i]) > 1e-5) {
        throw Error(Problem{files.robot, "muscle_force_scale", "", "", 0, "the written file does not load as fitted"});
      }
    }
    if (std::abs(back.effects.hysteresis_band - r.mechanics.robot.effects.hysteresis_band) > 1e-6 ||
        std::abs(back.body.mass_kg - r.mechanics.robot.body.mass_kg) > 1e-5 * r.mechanics.robot.body.mass_kg) {
      throw Error(Problem{files.robot, "effects", "", "", 0, "the written file does not load as fitted"});
    }
  }
  write_file(files.truth,
             "# The simulated robot is the identified one (robot.yaml beside this file): no offsets from it.\n"
             "mass_scale: 1.0\nmuscle_force_scale: 1.0\nvalve_time_constant_scale: 1.0\n"
             "com_offset_mm: [0.0, 0.0, 0.0]\nmuscle_spread: 0.0\nunmodelled_effects: true\n");
  (void)config::load_truth(files.truth);

  // report.md
  std::string md = fmt::format("# Identification: {}\n\nStarted from `{}`; {} samples fitted in {} iterations ({}); "
                               "residual sigma {:.4g} {} (the last fit), autocorrelation inflation {:.3g}, condition "
                               "{:.3g}.\n\n",
                               r.model, r.robot_file, r.fit_samples, r.iterations, r.termination, r.residual_sigma,
                               r.residual_unit, r.inflation, r.condition);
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
  if (!r.laws.empty()) {
    md += "\n## The force laws compared (Akaike's information criterion, N ln(RSS/N) + 2k)\n\n| law | fitted "
          "parameters | RSS [deg²] | AIC | kept |\n|---|---|---|---|---|\n";
    for (const auto& l : r.laws) {
      md += fmt::format("| {} | {} | {:.6g} | {:.1f} | {} |\n", l.law, l.parameters, l.rss, l.aic, l.chosen ? "yes" : "");
    }
  }
  md += "\n## Validation (data not used for the fit)\n\n| log | signal | samples | RMSE | fit [%] | max residual "
        "autocorrelation (lags 1-50) | lags outside the 99 % band |\n|---|---|---|---|---|---|---|\n";
  for (const auto& s : r.validation) {
    md += fmt::format("| `{}` | {} | {} | {:.4g} {} | {} | {:.3f} | {:.0f} % |\n", s.file, s.signal, s.samples, s.rmse,
                      s.unit, std::isfinite(s.fit_pct) ? fmt::format("{:.2f}", s.fit_pct) : "— (hardly moves)",
                      s.max_autocorrelation, 100.0 * s.outside_band_fraction);
  }
  if (!r.warnings.empty()) {
    md += "\n## Warnings\n\n";
    for (const auto& w : r.warnings) md += "- " + w + "\n";
  }
  if (r.has_valve) md += "\n![measured and predicted pressures on validation data](valve.png)\n";
  if (r.has_mechanics) md += "\n![measured and predicted angles on validation data](platform.png)\n";
  write_file(files.report, md);

  // The figures: the first validation log of each fit, measured against predicted, and the residuals.
  auto first_validation = [&](const char* unit) -> const SignalValidation* {
    for (const auto& v : r.validation) {
      if (v.unit == unit) return &v;
    }
    return nullptr;
  };
  if (const SignalValidation* v = r.has_valve ? first_validation("bar") : nullptr) {
    const ValveLog log = read_valve_log(v->file);
    const auto pred = predict_valve_pressures(log, r.fitted);
    draw_validation(files.figure, (dir / "valve-validation.dat").string(), "valve model on " + log.file,
                    "pressure [bar]", "residual [bar]", {"p1", "p2", "p3"}, log.t_s,
                    {&log.pressure_bar[0], &log.pressure_bar[1], &log.pressure_bar[2]}, {&pred[0], &pred[1], &pred[2]});
  }
  if (const SignalValidation* v = r.has_mechanics ? first_validation("deg") : nullptr) {
    const MechanicsLog log = read_mechanics_log(v->file);
    const auto pred = predict_mechanics_angles(log, r.mechanics);
    draw_validation(files.platform_figure, (dir / "platform-validation.dat").string(), "platform model on " + log.file,
                    "angle [deg]", "residual [deg]", {"theta", "phi"}, log.t_s, {&log.angle_deg[0], &log.angle_deg[1]},
                    {&pred[0], &pred[1]});
  }
  return files;
}

}  // namespace softankle::experiment

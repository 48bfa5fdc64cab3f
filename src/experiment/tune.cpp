#include "softankle/experiment/tune.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <exception>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <nlohmann/json.hpp>
#include <nlopt.hpp>
#include <sstream>

#include "softankle/config/loader.hpp"
#include "softankle/core/error.hpp"
#include "softankle/experiment/output.hpp"
#include "softankle/experiment/reproduce.hpp"

namespace softankle::experiment {

namespace fs = std::filesystem;

namespace {

const std::vector<std::string> kControllers{"bs-smc", "abs-smc", "abs-smc-bounded"};
const std::vector<std::string> kStatistics{"mean", "max", "p90"};
const std::vector<std::string> kOutputs{"gains.yaml", "tune.md", "tune.json", "history.csv"};
constexpr double kInfeasibleFactor = 10.0;  // an infeasible point's objective: this x the penalty (never run)

std::string num(double v) { return fmt::format("{}", v); }  // the shortest text that reads back the same
std::string pair_text(double a, double b) { return "[" + num(a) + ", " + num(b) + "]"; }
std::string fixed(double v, int digits = 4) {
  return std::isfinite(v) ? fmt::format("{:.{}g}", v, digits) : std::string("-");
}

std::string joined(const std::vector<std::string>& v, const char* sep = ", ") {
  std::string s;
  for (const auto& x : v) s.append(s.empty() ? "" : sep).append(x);
  return s;
}

bool is_abs(const std::string& c) { return c == "abs-smc" || c == "abs-smc-bounded"; }

Vec2& field(control::ControllerConfig& c, const std::string& key) {
  if (key == "gains.c1") return c.smc.gains.c1;
  if (key == "gains.k1") return c.smc.gains.k1;
  if (key == "gains.h") return c.smc.gains.h;
  if (key == "gains.beta") return c.smc.gains.beta;
  if (key == "observer.xi2") return c.smc.observer.xi2;
  throw Error(Problem{"", "parameter", key, "gains.c1, gains.k1, gains.h, gains.beta or observer.xi2"});
}
Vec2 field_of(const control::ControllerConfig& c, const std::string& key) {
  control::ControllerConfig copy = c;
  return field(copy, key);
}

/// The per-axis values a parameter sets.
Vec2 axis_values(const TuneParameter& p, double v, const control::ControllerConfig& shipped) {
  if (p.name == "xi2_scale") {
    const Vec2 base = field_of(shipped, p.key);
    return Vec2{v * base[0], v * base[1]};
  }
  return Vec2{v, v};
}

control::ControllerConfig config_at(const std::vector<TuneParameter>& params, const std::vector<double>& values,
                                    const control::ControllerConfig& shipped) {
  control::ControllerConfig c = shipped;
  for (std::size_t i = 0; i < params.size(); ++i) field(c, params[i].key) = axis_values(params[i], values[i], shipped);
  return c;
}

/// The cache's key: every per-axis value the parameters set.
std::vector<double> config_key(const std::vector<TuneParameter>& params, const control::ControllerConfig& c) {
  std::vector<double> k;
  for (const auto& p : params) {
    const Vec2 v = field_of(c, p.key);
    k.push_back(v[0]);
    k.push_back(v[1]);
  }
  return k;
}

/// Whether a condition of control::gain_conditions depends on the tuned keys (the others are constants of the
/// shipped file, which holds them).
bool tuned_condition(const control::GainCondition& c) {
  return c.gain.find("gains.") != std::string::npos || c.gain.find("observer.xi2") != std::string::npos;
}

bool all_hold(const std::vector<control::GainCondition>& conds) {
  return std::all_of(conds.begin(), conds.end(), [](const auto& c) { return c.holds; });
}

double statistic_of(std::vector<double> v, const std::string& s) {
  if (v.empty()) return std::numeric_limits<double>::quiet_NaN();
  if (s == "mean") {
    double sum = 0.0;
    for (double x : v) sum += x;
    return sum / static_cast<double>(v.size());
  }
  std::sort(v.begin(), v.end());
  if (s == "max") return v.back();
  // p90: linear interpolation between the closest ranks (numpy's default)
  const double pos = 0.9 * static_cast<double>(v.size() - 1);
  const auto lo = static_cast<std::size_t>(std::floor(pos));
  const std::size_t hi = std::min(lo + 1, v.size() - 1);
  return v[lo] + (pos - static_cast<double>(lo)) * (v[hi] - v[lo]);
}

double median_of(std::vector<double> v) {
  if (v.empty()) return std::numeric_limits<double>::quiet_NaN();
  std::sort(v.begin(), v.end());
  const std::size_t n = v.size();
  return n % 2 == 1 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

double task_value(const StudyTaskResult& r, const TuneMetric& m, double penalty) {
  if (r.status != "done" || !r.completed) return penalty;
  double v = 0.0;
  if (m.width == 1) {
    v = r.metric(m.base);
  } else if (m.index) {
    v = r.metric(fmt::format("{}[{}]", m.base, *m.index));
  } else {
    v = -std::numeric_limits<double>::infinity();
    for (std::size_t i = 0; i < m.width; ++i) {
      const double x = r.metric(fmt::format("{}[{}]", m.base, i));
      v = std::isfinite(x) ? std::max(v, x) : std::numeric_limits<double>::quiet_NaN();
      if (!std::isfinite(v)) break;
    }
  }
  return std::isfinite(v) ? v : penalty;
}

std::string seeds_text(const std::vector<std::uint64_t>& s) {
  if (s.empty()) return "";
  bool contiguous = true;
  for (std::size_t i = 1; i < s.size(); ++i) contiguous = contiguous && s[i] == s[i - 1] + 1;
  if (contiguous) return fmt::format("{}:{}", s.front(), s.back() + 1);
  std::vector<std::string> t;
  for (auto x : s) t.push_back(std::to_string(x));
  return joined(t);
}

const char* result_text(nlopt::result r) {
  switch (r) {
    case nlopt::SUCCESS: return "success";
    case nlopt::STOPVAL_REACHED: return "stopval reached";
    case nlopt::FTOL_REACHED: return "ftol reached";
    case nlopt::XTOL_REACHED: return "xtol reached";
    case nlopt::MAXEVAL_REACHED: return "budget spent";
    case nlopt::MAXTIME_REACHED: return "time limit";
    case nlopt::ROUNDOFF_LIMITED: return "roundoff limited";
    case nlopt::FORCED_STOP: return "stopped";
    default: return "failure";
  }
}

std::string read_text(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw Error(Problem{path, "", "", "", 0, "cannot be read"});
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

/// The search's state, shared by NLopt's callbacks.
struct Search {
  const std::vector<TuneParameter>* params = nullptr;
  const control::ControllerConfig* shipped = nullptr;
  const std::vector<StudyTask>* tasks = nullptr;
  const TuneOptions* options = nullptr;
  const TuneProgress* progress = nullptr;
  std::vector<std::size_t> constraint_rows;  // the indexes of the tuned conditions in gain_conditions
  std::map<std::vector<double>, TuneScore> cache;
  std::vector<TuneEvaluation>* history = nullptr;
  std::string phase;
  int budget = 0;
  double best = std::numeric_limits<double>::infinity();
  std::vector<double> best_x;  // log space
  std::exception_ptr error;
};

double evaluate(Search& s, const std::vector<double>& x) {
  std::vector<double> values(x.size());
  for (std::size_t i = 0; i < x.size(); ++i) values[i] = std::exp(x[i]);
  TuneEvaluation e;
  e.index = s.history->size();
  e.phase = s.phase;
  e.values = values;
  const control::ControllerConfig cfg = config_at(*s.params, values, *s.shipped);
  e.feasible = all_hold(control::gain_conditions(cfg));
  if (!e.feasible) {
    e.ran = false;
    e.objective = kInfeasibleFactor * s.options->penalty;
  } else {
    const std::vector<double> key = config_key(*s.params, cfg);
    auto it = s.cache.find(key);
    if (it != s.cache.end()) {
      e.ran = false;
    } else {
      it = s.cache.emplace(key, score_tasks(*s.tasks, tune_overrides(*s.params, values, *s.shipped), *s.options))
               .first;
    }
    e.objective = it->second.objective;
    e.stopped = it->second.stopped;
    e.failed = it->second.failed;
    if (e.objective < s.best) {
      s.best = e.objective;
      s.best_x = x;
    }
  }
  s.history->push_back(e);
  if (*s.progress) (*s.progress)(e, s.budget, s.best);
  return e.objective;
}

double objective_cb(const std::vector<double>& x, std::vector<double>& /*grad*/, void* data) {
  auto* s = static_cast<Search*>(data);
  try {
    return evaluate(*s, x);
  } catch (...) {
    s->error = std::current_exception();
    throw nlopt::forced_stop();
  }
}

void constraints_cb(unsigned m, double* result, unsigned n, const double* x, double* /*grad*/, void* data) {
  auto* s = static_cast<Search*>(data);
  std::vector<double> values(n);
  for (unsigned i = 0; i < n; ++i) values[i] = std::exp(x[i]);
  const auto conds = control::gain_conditions(config_at(*s->params, values, *s->shipped));
  // g(x) = -value <= 0: every tuned condition is "value > 0" (or >= 0)
  for (unsigned k = 0; k < m; ++k) result[k] = -conds[s->constraint_rows[k]].value;
}

TunePhase run_phase(Search& s, nlopt::algorithm alg, const char* name, int budget, std::vector<double>& x,
                    const std::vector<double>& lb, const std::vector<double>& ub) {
  const auto n = static_cast<unsigned>(x.size());
  nlopt::opt opt(alg, n);
  opt.set_lower_bounds(lb);
  opt.set_upper_bounds(ub);
  opt.set_min_objective(objective_cb, &s);
  if (!s.constraint_rows.empty()) {
    opt.add_inequality_mconstraint(constraints_cb, &s, std::vector<double>(s.constraint_rows.size(), 0.0));
  }
  opt.set_maxeval(budget);
  if (alg == nlopt::GN_ISRES) {
    // A few generations within the budget: NLopt's default population, 20 (n + 1), would not finish one.
    opt.set_population(static_cast<unsigned>(std::clamp(budget / 3, static_cast<int>(n) + 1, 20 * (static_cast<int>(n) + 1))));
  } else {
    std::vector<double> step(n);
    for (unsigned i = 0; i < n; ++i) step[i] = 0.1 * (ub[i] - lb[i]);
    opt.set_initial_step(step);
    opt.set_xtol_abs(1e-4);  // in log space: a relative change of 0.01 %
  }
  s.phase = name;
  const std::size_t before = s.history->size();
  nlopt::srand(s.options->nlopt_seed);
  double minf = 0.0;
  nlopt::result res = nlopt::FAILURE;
  try {
    res = opt.optimize(x, minf);
  } catch (const nlopt::forced_stop&) {
    if (s.error) std::rethrow_exception(s.error);
    res = nlopt::FORCED_STOP;
  } catch (const nlopt::roundoff_limited&) {
    res = nlopt::ROUNDOFF_LIMITED;
  } catch (const std::exception& e) {
    if (s.error) std::rethrow_exception(s.error);
    throw Error(Problem{"", "nlopt", name, "", 0, e.what()});
  }
  TunePhase p;
  p.name = name;
  p.algorithm = alg == nlopt::GN_ISRES ? "GN_ISRES" : "LN_COBYLA";
  p.budget = budget;
  p.evaluations = static_cast<int>(s.history->size() - before);
  p.best = s.best;
  p.result = result_text(res);
  return p;
}

}  // namespace

std::vector<TuneParameter> tune_parameters(const std::string& controller) {
  if (std::find(kControllers.begin(), kControllers.end(), controller) == kControllers.end()) {
    throw Error(Problem{"", "CONTROLLER", controller, "bs-smc, abs-smc or abs-smc-bounded (the sliding-mode "
                                                      "controllers whose gains tune sets)"});
  }
  std::vector<TuneParameter> p{{"c1", "gains.c1", "1/s", 0.5, 50.0},
                               {"k1", "gains.k1", "1/s", 0.5, 50.0},
                               {"h", "gains.h", "1/s", 5.0, 500.0}};
  if (is_abs(controller)) {
    p.push_back({"xi2_scale", "observer.xi2", "-", 0.125, 8.0});
  } else {
    p.push_back({"beta", "gains.beta", "rad/s", 0.1, 20.0});
  }
  return p;
}

config::Overrides tune_overrides(const std::vector<TuneParameter>& params, const std::vector<double>& values,
                                 const control::ControllerConfig& shipped) {
  config::Overrides o;
  for (std::size_t i = 0; i < params.size(); ++i) {
    const Vec2 v = axis_values(params[i], values.at(i), shipped);
    o.push_back({"controller." + params[i].key, pair_text(v[0], v[1])});
  }
  return o;
}

config::Overrides tune_overrides_of(const std::vector<TuneParameter>& params, const control::ControllerConfig& cfg) {
  config::Overrides o;
  for (const auto& p : params) {
    const Vec2 v = field_of(cfg, p.key);
    o.push_back({"controller." + p.key, pair_text(v[0], v[1])});
  }
  return o;
}

TuneMetric parse_tune_metric(const std::string& text) {
  std::vector<std::string> accepted;
  for (const auto& n : study_metric_names()) {
    if (n != "samples" && n != "desired_range_deg") accepted.push_back(n);
  }
  const Problem bad{"", "--objective", text,
                    "an error metric: " + joined(accepted) +
                        "; an array metric alone is the largest of its axes, NAME[i] one axis (angles 0-1, "
                        "actuators 0-2)"};
  TuneMetric m;
  m.name = text;
  m.base = text;
  const std::size_t open = text.find('[');
  if (open != std::string::npos) {
    if (text.back() != ']' || open + 2 > text.size() - 1) throw Error(bad);
    const std::string idx = text.substr(open + 1, text.size() - open - 2);
    if (idx.empty() || idx.size() > 2 || !std::all_of(idx.begin(), idx.end(), [](char c) { return c >= '0' && c <= '9'; }))
      throw Error(bad);
    m.base = text.substr(0, open);
    m.index = static_cast<std::size_t>(std::stoul(idx));
  }
  if (std::find(accepted.begin(), accepted.end(), m.base) == accepted.end()) throw Error(bad);
  // the widths of the metric columns (study.hpp): actuators x1..x3, angles theta and phi
  m.width = m.base.rfind("actuator_", 0) == 0 ? 3 : 2;
  if (m.index && *m.index >= m.width) throw Error(bad);
  return m;
}

std::vector<std::uint64_t> parse_seed_range(const std::string& text) {
  const Problem bad{"", "--held-out-seeds", text,
                    "A:B, the seeds A to B-1 (0 <= A < B <= 2147483648, at most 10000 seeds)"};
  const std::size_t colon = text.find(':');
  if (colon == std::string::npos || colon == 0 || colon + 1 >= text.size()) throw Error(bad);
  const auto digits = [](const std::string& s) {
    return !s.empty() && s.size() <= 10 && std::all_of(s.begin(), s.end(), [](char c) { return c >= '0' && c <= '9'; });
  };
  const std::string a_text = text.substr(0, colon), b_text = text.substr(colon + 1);
  if (!digits(a_text) || !digits(b_text)) throw Error(bad);
  const std::uint64_t a = std::stoull(a_text), b = std::stoull(b_text);
  if (!(a < b && b <= 2147483648ULL && b - a <= 10000)) throw Error(bad);
  std::vector<std::uint64_t> s;
  for (std::uint64_t x = a; x < b; ++x) s.push_back(x);
  return s;
}

void validate(const TuneOptions& o, const config::StudySpec& spec) {
  std::vector<Problem> problems;
  const bool known = std::find(kControllers.begin(), kControllers.end(), o.controller) != kControllers.end();
  std::vector<TuneParameter> params;
  if (!known) {
    problems.push_back({"", "CONTROLLER", o.controller,
                        "bs-smc, abs-smc or abs-smc-bounded (the sliding-mode controllers whose gains tune sets)"});
  } else {
    params = tune_parameters(o.controller);
    if (std::find(spec.controllers.begin(), spec.controllers.end(), o.controller) == spec.controllers.end()) {
      problems.push_back({spec.file, "controllers", "[" + joined(spec.controllers) + "]",
                          "a list that holds " + o.controller + " (tune runs only its tasks)"});
    }
  }
  const auto check_key = [&](const std::string& where, const std::string& key) {
    for (const char* k : {"controller.gains.", "controller.observer.xi2"}) {
      if (key.rfind(k, 0) == 0) {
        problems.push_back({spec.file, where, key, "a key that tune does not set (not controller.gains.* or "
                                                   "controller.observer.xi2)"});
        return;
      }
    }
  };
  for (std::size_t i = 0; i < spec.grid.size(); ++i) check_key(fmt::format("grid[{}].key", i), spec.grid[i].key);
  for (std::size_t i = 0; i < spec.sampled.size(); ++i)
    check_key(fmt::format("sample.parameters[{}].key", i), spec.sampled[i].key);
  try {
    parse_tune_metric(o.objective);
  } catch (const Error& e) {
    problems.insert(problems.end(), e.problems().begin(), e.problems().end());
  }
  if (std::find(kStatistics.begin(), kStatistics.end(), o.statistic) == kStatistics.end()) {
    problems.push_back({"", "--statistic", o.statistic, "mean, max or p90 (over the tasks)"});
  }
  if (o.evaluations < 1 || o.evaluations > 100000) {
    problems.push_back({"", "--evaluations", std::to_string(o.evaluations), "an integer in [1, 100000]"});
  }
  if (!(o.global_fraction > 0.0 && o.global_fraction <= 1.0)) {
    problems.push_back({"", "global_fraction", num(o.global_fraction), "a fraction in (0, 1]"});
  }
  if (!(o.penalty > 0.0 && std::isfinite(o.penalty))) {
    problems.push_back({"", "penalty", num(o.penalty), "a finite number > 0"});
  }
  for (const auto& bound : o.bounds) {
    const std::string& name = bound.first;  // a plain reference: clang 14 cannot capture a structured binding
    const auto& b = bound.second;
    const std::string text = fmt::format("{}={}:{}", name, num(b.first), num(b.second));
    const bool named = std::any_of(params.begin(), params.end(), [&](const auto& p) { return p.name == name; });
    if (known && !named) {
      std::vector<std::string> names;
      for (const auto& p : params) names.push_back(p.name);
      problems.push_back({"", "--bound", text, "NAME=LO:HI with NAME one of " + joined(names)});
    } else if (!(b.first > 0.0 && b.first < b.second && std::isfinite(b.second))) {
      problems.push_back({"", "--bound", text, "NAME=LO:HI with 0 < LO < HI (the search is in log space)"});
    }
  }
  if (o.start && known) {
    bool ok = o.start->size() == params.size();
    for (double v : *o.start) ok = ok && v > 0.0 && std::isfinite(v);
    if (!ok) {
      std::vector<std::string> t;
      for (double v : *o.start) t.push_back(num(v));
      problems.push_back({"", "start", "[" + joined(t) + "]",
                          fmt::format("{} numbers > 0 (one per parameter)", params.size())});
    }
  }
  for (const auto s : o.held_out_seeds) {
    if (std::find(spec.seeds.begin(), spec.seeds.end(), s) != spec.seeds.end()) {
      std::vector<std::string> t;
      for (auto x : spec.seeds) t.push_back(std::to_string(x));
      problems.push_back({"", "--held-out-seeds", seeds_text(o.held_out_seeds),
                          "seeds that are not the study's training seeds (" + joined(t) + ")"});
      break;
    }
  }
  if (!problems.empty()) throw Error(std::move(problems));
}

std::vector<StudyTask> tune_tasks(const config::StudySpec& spec, const std::string& controller,
                                  const std::optional<std::vector<std::uint64_t>>& seeds) {
  config::StudySpec s = spec;
  if (seeds) s.seeds = *seeds;
  std::vector<StudyTask> out;
  for (auto& t : expand_study(s)) {
    if (t.controller == controller) out.push_back(std::move(t));
  }
  return out;
}

TuneScore score_tasks(const std::vector<StudyTask>& tasks, const config::Overrides& gains, const TuneOptions& o) {
  const TuneMetric metric = parse_tune_metric(o.objective);
  std::vector<StudyTaskResult> results(tasks.size());
  parallel_for(tasks.size(), o.jobs, [&](std::size_t i) {
    StudyTask t = tasks[i];
    t.overrides.insert(t.overrides.end(), gains.begin(), gains.end());
    results[i] = run_study_task(t);
  });
  TuneScore s;
  s.tasks = tasks.size();
  std::vector<std::string> names;
  std::map<std::string, std::vector<double>> columns;
  for (const auto& r : results) {
    s.values.push_back(task_value(r, metric, o.penalty));
    if (r.status != "done") {
      ++s.failed;
      continue;
    }
    if (!r.completed) ++s.stopped;
    for (const auto& [name, v] : r.metrics) {
      if (columns.find(name) == columns.end()) names.push_back(name);
      auto& c = columns[name];
      if (std::isfinite(v)) c.push_back(v);
    }
  }
  s.objective = statistic_of(s.values, o.statistic);
  for (const auto& n : names) s.medians.emplace_back(n, median_of(columns[n]));
  return s;
}

std::string tuned_controller_yaml(const std::string& controller, const config::Overrides& overrides,
                                  const std::string& header) {
  const std::string path =
      config::config_path("controllers/" + control::parse_controller_name(controller).file_stem + ".yaml");
  const std::string text = read_text(path);
  std::map<std::pair<std::string, std::string>, std::string> want;  // (section, key) -> value
  for (const auto& o : overrides) {
    const std::string k = o.key.substr(std::string("controller.").size());
    const std::size_t dot = k.find('.');
    want[{k.substr(0, dot), k.substr(dot + 1)}] = o.value;
  }
  std::istringstream in(text);
  std::string line, section, out = header;
  std::size_t replaced = 0;
  while (std::getline(in, line)) {
    if (!line.empty() && line[0] != ' ' && line[0] != '#' && line.find(':') != std::string::npos) {
      section = line.substr(0, line.find(':'));
    } else if (line.rfind("  ", 0) == 0 && line.size() > 2 && line[2] != ' ') {
      const std::size_t colon = line.find(':');
      if (colon != std::string::npos) {
        const auto it = want.find({section, line.substr(2, colon - 2)});
        const std::size_t open = line.find('[', colon), close = line.find(']', colon);
        if (it != want.end() && open != std::string::npos && close != std::string::npos) {
          std::string rest = line.substr(close + 1);
          line = line.substr(0, colon + 1) + " " + it->second + rest;
          ++replaced;
        }
      }
    }
    out += line + "\n";
  }
  if (replaced != want.size()) {
    throw Error(Problem{path, "", "", "", 0,
                        fmt::format("{} of the {} tuned keys found in the shipped file", replaced, want.size())});
  }
  // The text must read back to the tuned gains exactly.
  const control::ControllerConfig back = config::load_controller_config_text(out, path);
  for (const auto& o : overrides) {
    const Vec2 v = field_of(back, o.key.substr(std::string("controller.").size()));
    if (pair_text(v[0], v[1]) != o.value) {
      throw Error(Problem{path, o.key, pair_text(v[0], v[1]), o.value, 0, "the written file reads back otherwise"});
    }
  }
  return out;
}

TuneResult tune_controller(const config::StudySpec& spec, const TuneOptions& options, const TuneProgress& progress) {
  const auto t0 = std::chrono::steady_clock::now();
  validate(options, spec);
  TuneResult r;
  r.options = options;
  r.study = spec;
  r.parameters = tune_parameters(options.controller);
  for (auto& p : r.parameters) {
    for (const auto& [name, b] : options.bounds) {
      if (name == p.name) {
        p.lower = b.first;
        p.upper = b.second;
      }
    }
  }
  if (!options.out_dir.empty()) prepare_output_dir(options.out_dir, kOutputs, options.overwrite);
  const control::ControllerConfig shipped = config::load_named_controller_config(options.controller);
  r.calibrated_config = shipped;
  r.calibrated_conditions = control::gain_conditions(shipped);
  for (const auto& p : r.parameters) {
    const Vec2 v = field_of(shipped, p.key);
    r.calibrated.push_back(p.name == "xi2_scale" ? 1.0 : 0.5 * (v[0] + v[1]));
  }
  r.training_tasks = tune_tasks(spec, options.controller);
  r.held_out_seeds = options.held_out_seeds;

  Search s;
  s.params = &r.parameters;
  s.shipped = &shipped;
  s.tasks = &r.training_tasks;
  s.options = &options;
  s.progress = &progress;
  s.budget = options.evaluations;
  s.history = &r.history;
  for (std::size_t i = 0; i < r.calibrated_conditions.size(); ++i) {
    if (tuned_condition(r.calibrated_conditions[i])) s.constraint_rows.push_back(i);
  }

  // Evaluation 0: the shipped file as it is (outside the budget).
  r.calibrated_training = score_tasks(r.training_tasks, {}, options);
  {
    TuneEvaluation e;
    e.index = 0;
    e.phase = "calibrated";
    e.values = r.calibrated;
    e.objective = r.calibrated_training.objective;
    e.feasible = all_hold(r.calibrated_conditions);
    e.stopped = r.calibrated_training.stopped;
    e.failed = r.calibrated_training.failed;
    s.cache.emplace(config_key(r.parameters, shipped), r.calibrated_training);
    r.history.push_back(e);
    if (progress) progress(e, options.evaluations, e.objective);
  }

  const std::size_t n = r.parameters.size();
  std::vector<double> lb(n), ub(n), x(n);
  const std::vector<double> start = options.start ? *options.start : r.calibrated;
  for (std::size_t i = 0; i < n; ++i) {
    lb[i] = std::log(r.parameters[i].lower);
    ub[i] = std::log(r.parameters[i].upper);
    x[i] = std::clamp(std::log(start[i]), lb[i], ub[i]);
  }
  const int global = std::clamp(static_cast<int>(std::lround(options.global_fraction * options.evaluations)), 1,
                                options.evaluations);
  const int local = options.evaluations - global;
  r.phases.push_back(run_phase(s, nlopt::GN_ISRES, "global", global, x, lb, ub));
  if (local > 0 && !s.best_x.empty()) {
    x = s.best_x;
    r.phases.push_back(run_phase(s, nlopt::LN_COBYLA, "local", local, x, lb, ub));
  }
  if (s.best_x.empty()) {
    throw Error(Problem{"", "--bound", "", "", 0, "no point within the bounds satisfies the gain conditions (eq. 47)"});
  }
  for (double v : s.best_x) r.tuned.push_back(std::exp(v));
  r.tuned_config = config_at(r.parameters, r.tuned, shipped);
  r.tuned_conditions = control::gain_conditions(r.tuned_config);
  r.tuned_training = s.cache.at(config_key(r.parameters, r.tuned_config));
  r.tuned_overrides = tune_overrides(r.parameters, r.tuned, shipped);

  if (!options.held_out_seeds.empty()) {
    const auto held = tune_tasks(spec, options.controller, options.held_out_seeds);
    r.calibrated_held_out = score_tasks(held, {}, options);
    r.tuned_held_out = score_tasks(held, r.tuned_overrides, options);
  }

  const std::string header = fmt::format(
      "# Tuned by softankle tune (docs/tuning.md):\n#   {}\n# The {} of {} over the {} tasks of study {}: {} with the "
      "shipped gains, {} with these.\n# Only the lines of the tuned keys ({}) differ from\n"
      "# config/controllers/{}.yaml; its comments on their values describe the shipped gains.\n",
      options.command.empty() ? "softankle tune " + options.controller : options.command, options.statistic,
      options.objective, r.training_tasks.size(), spec.name, fixed(r.calibrated_training.objective, 6),
      fixed(r.tuned_training.objective, 6),
      [&] {
        std::vector<std::string> k;
        for (const auto& p : r.parameters) k.push_back(p.key);
        return joined(k);
      }(),
      control::parse_controller_name(options.controller).file_stem);
  r.gains_yaml = tuned_controller_yaml(options.controller, r.tuned_overrides, header);
  r.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();

  if (!options.out_dir.empty()) {
    const fs::path dir(options.out_dir);
    const std::vector<std::pair<std::string, std::string>> files{{"gains.yaml", r.gains_yaml},
                                                                 {"history.csv", render_tune_history_csv(r)},
                                                                 {"tune.json", render_tune_json(r)},
                                                                 {"tune.md", render_tune_markdown(r)}};
    for (const auto& [name, text] : files) {
      const std::string path = (dir / name).string();
      write_file(path, text);
      r.files.push_back(path);
    }
  }
  return r;
}

// ---- rendering ---------------------------------------------------------------------------------------------------

namespace {

nlohmann::json score_json(const TuneScore& s) {
  nlohmann::json j;
  j["objective"] = s.objective;
  j["tasks"] = s.tasks;
  j["stopped"] = s.stopped;
  j["failed"] = s.failed;
  j["values"] = s.values;
  nlohmann::json m = nlohmann::json::object();
  for (const auto& [name, v] : s.medians) m[name] = std::isfinite(v) ? nlohmann::json(v) : nlohmann::json();
  j["medians"] = m;
  return j;
}

nlohmann::json conditions_json(const std::vector<control::GainCondition>& conds) {
  nlohmann::json a = nlohmann::json::array();
  for (const auto& c : conds) {
    if (tuned_condition(c)) a.push_back({{"condition", c.name}, {"gain", c.gain}, {"value", c.value}, {"holds", c.holds}});
  }
  return a;
}

double median_named(const TuneScore& s, const std::string& name) {
  for (const auto& [n, v] : s.medians) {
    if (n == name) return v;
  }
  return std::numeric_limits<double>::quiet_NaN();
}

}  // namespace

std::string render_tune_json(const TuneResult& r) {
  nlohmann::json j;
  j["controller"] = r.options.controller;
  j["command"] = r.options.command;
  j["study"] = {{"name", r.study.name}, {"file", r.study.file}, {"tasks", r.training_tasks.size()},
                {"seeds", r.study.seeds}};
  j["objective"] = {{"metric", r.options.objective}, {"statistic", r.options.statistic},
                    {"penalty", r.options.penalty}, {"infeasible", kInfeasibleFactor * r.options.penalty}};
  nlohmann::json params = nlohmann::json::array();
  for (std::size_t i = 0; i < r.parameters.size(); ++i) {
    const auto& p = r.parameters[i];
    const Vec2 c = field_of(r.calibrated_config, p.key), t = field_of(r.tuned_config, p.key);
    params.push_back({{"name", p.name}, {"key", p.key}, {"unit", p.unit}, {"lower", p.lower}, {"upper", p.upper},
                      {"calibrated", r.calibrated[i]}, {"tuned", r.tuned[i]},
                      {"calibrated_axes", {c[0], c[1]}}, {"tuned_axes", {t[0], t[1]}}});
  }
  j["parameters"] = params;
  nlohmann::json phases = nlohmann::json::array();
  for (const auto& p : r.phases) {
    phases.push_back({{"phase", p.name}, {"algorithm", p.algorithm}, {"budget", p.budget},
                      {"evaluations", p.evaluations}, {"best", p.best}, {"result", p.result}});
  }
  j["optimiser"] = {{"nlopt_seed", r.options.nlopt_seed}, {"evaluations", r.options.evaluations}, {"phases", phases}};
  j["conditions"] = {{"calibrated", conditions_json(r.calibrated_conditions)},
                     {"tuned", conditions_json(r.tuned_conditions)}};
  j["training"] = {{"calibrated", score_json(r.calibrated_training)}, {"tuned", score_json(r.tuned_training)}};
  if (r.tuned_held_out && r.calibrated_held_out) {
    j["held_out"] = {{"seeds", r.held_out_seeds},
                     {"calibrated", score_json(*r.calibrated_held_out)},
                     {"tuned", score_json(*r.tuned_held_out)}};
  } else {
    j["held_out"] = nullptr;
  }
  nlohmann::json tuned = nlohmann::json::object();
  for (const auto& o : r.tuned_overrides) tuned[o.key] = o.value;
  j["tuned_overrides"] = tuned;
  j["wall_s"] = r.wall_s;
  return j.dump(2) + "\n";
}

std::string render_tune_history_csv(const TuneResult& r) {
  std::string s = "index,phase";
  for (const auto& p : r.parameters) s.append(",").append(p.name);
  s += ",objective,feasible,ran,stopped,failed\n";
  for (const auto& e : r.history) {
    s += fmt::format("{},{}", e.index, e.phase);
    for (double v : e.values) s.append(",").append(num(v));
    s += fmt::format(",{},{},{},{},{}\n", num(e.objective), e.feasible ? 1 : 0, e.ran ? 1 : 0, e.stopped, e.failed);
  }
  return s;
}

std::string render_tune_markdown(const TuneResult& r) {
  const auto& o = r.options;
  std::string md = fmt::format("# Tuning {}: {} of {}\n\n", o.controller, o.statistic, o.objective);
  if (!o.command.empty()) md += fmt::format("```sh\n{}\n```\n\n", o.command);
  std::vector<std::string> seeds;
  for (auto x : r.study.seeds) seeds.push_back(std::to_string(x));
  md += fmt::format("**Study** `{}` ({}): {} training tasks of {} ({} scenarios x {} robots x seeds {}).", r.study.name,
                    r.study.file.empty() ? "built in code" : r.study.file, r.training_tasks.size(), o.controller,
                    r.study.scenarios.size(),
                    r.study.seeds.empty() ? 0 : r.training_tasks.size() / r.study.scenarios.size() / r.study.seeds.size(),
                    joined(seeds));
  if (!r.study.sampled.empty()) {
    std::vector<std::string> ps;
    for (const auto& p : r.study.sampled) ps.push_back(fmt::format("{} in [{}, {}]", p.key, num(p.from), num(p.to)));
    md += fmt::format(" Sample: {} {} ({}), seed {}.", r.study.sample_count, r.study.sample_method, joined(ps),
                      r.study.sample_seed);
  }
  md += fmt::format(
      "\n\n**Objective**: the {} over the tasks of {} (an array metric without an index: the largest axis of each "
      "task), minimised. A task the supervisor stopped or that failed counts {} (the penalty); gains that violate "
      "the conditions below are never run and count {}.\n\n",
      o.statistic, o.objective, num(o.penalty), num(kInfeasibleFactor * o.penalty));

  md += "## The optimiser\n\n| phase | algorithm | budget | evaluations | best objective after it | NLopt |\n"
        "|---|---|---:|---:|---:|---|\n";
  md += fmt::format("| calibrated | the shipped file | 1 | 1 | {} | |\n", fixed(r.calibrated_training.objective, 6));
  for (const auto& p : r.phases) {
    md += fmt::format("| {} | {} | {} | {} | {} | {} |\n", p.name, p.algorithm, p.budget, p.evaluations,
                      fixed(p.best, 6), p.result);
  }
  std::size_t ran = 0, infeasible = 0;
  for (const auto& e : r.history) {
    ran += e.ran ? 1 : 0;
    infeasible += e.feasible ? 0 : 1;
  }
  md += fmt::format("\n{} evaluations in all ({} run, {} refused by the conditions, the rest repeats of earlier "
                    "gains), NLopt seed {}, {:.1f} s. Every evaluation is in history.csv.\n\n",
                    r.history.size(), ran, infeasible, o.nlopt_seed, r.wall_s);

  md += "## The gains\n\n| parameter | key | bounds | calibrated | tuned |\n|---|---|---|---:|---:|\n";
  for (std::size_t i = 0; i < r.parameters.size(); ++i) {
    const auto& p = r.parameters[i];
    const Vec2 c = field_of(r.calibrated_config, p.key), t = field_of(r.tuned_config, p.key);
    md += fmt::format("| {} [{}] | {} | [{}, {}] | {} = [{}, {}] | {} = [{}, {}] |\n", p.name, p.unit, p.key,
                      num(p.lower), num(p.upper), fixed(r.calibrated[i]), fixed(c[0]), fixed(c[1]), fixed(r.tuned[i]),
                      fixed(t[0]), fixed(t[1]));
  }
  md += "\n### The conditions (eq. 47)\n\n| condition | calibrated | tuned |\n|---|---:|---:|\n";
  for (std::size_t i = 0; i < r.calibrated_conditions.size() && i < r.tuned_conditions.size(); ++i) {
    const auto& c = r.calibrated_conditions[i];
    const auto& t = r.tuned_conditions[i];
    if (!tuned_condition(c)) continue;
    md += fmt::format("| {} | {} {} | {} {} |\n", c.name, fixed(c.value, 6), c.holds ? "ok" : "FAIL",
                      fixed(t.value, 6), t.holds ? "ok" : "FAIL");
  }
  const auto table = [&](const TuneScore& cal, const TuneScore& tun) {
    std::string t = "| | calibrated | tuned |\n|---|---:|---:|\n";
    t += fmt::format("| objective ({} of {}) | {} | {} |\n", o.statistic, o.objective, fixed(cal.objective, 6),
                     fixed(tun.objective, 6));
    t += fmt::format("| tasks | {} | {} |\n", cal.tasks, tun.tasks);
    t += fmt::format("| stopped by the supervisor | {} | {} |\n", cal.stopped, tun.stopped);
    t += fmt::format("| failed | {} | {} |\n", cal.failed, tun.failed);
    for (const auto& [name, v] : cal.medians) {
      if (name.rfind("desired_range_deg", 0) == 0 || name == "samples") continue;  // the same for any gains
      t += fmt::format("| median {} | {} | {} |\n", name, fixed(v), fixed(median_named(tun, name)));
    }
    return t;
  };
  md += "\n## Training tasks\n\n" + table(r.calibrated_training, r.tuned_training);
  if (r.calibrated_held_out && r.tuned_held_out) {
    md += fmt::format("\n## Held out: the same tasks with seeds {}\n\n", seeds_text(r.held_out_seeds));
    md += "Other noise streams, muscle spreads and subject impedances than the training seeds; the same sampled "
          "robots.\n\n";
    md += table(*r.calibrated_held_out, *r.tuned_held_out);
  }
  md += "\n## Files\n\n- `gains.yaml`: the controller file with the tuned gains (`softankle gains-check`, `softankle "
        "simulate --controller-config`)\n- `tune.json`: these figures\n- `history.csv`: every evaluation\n";
  return md;
}

}  // namespace softankle::experiment

#include "softankle/experiment/calibrate.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <cerrno>
#include <cstring>
#include <optional>
#include <fstream>
#include <limits>
#include <map>
#include <mutex>
#include <nlohmann/json.hpp>
#include <thread>
#include <tuple>

#include "softankle/config/loader.hpp"
#include "softankle/core/error.hpp"
#include "softankle/core/input_file.hpp"
#include "softankle/experiment/output.hpp"
#include "softankle/experiment/report.hpp"
#include "softankle/experiment/study.hpp"
#include "softankle/experiment/study_report.hpp"

namespace softankle::experiment {

namespace fs = std::filesystem;

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr std::uint64_t kMaxSeed = 2147483647ULL;
constexpr std::uint64_t kSeedStride = 1000;  // seed k of a robot of the sample: its own + k * this
constexpr std::size_t kMinAccepted = 5;
const double kLog13 = std::log(1.3);

double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

std::string value_text(double v) { return fmt::format("{:.6g}", v); }

}  // namespace

// ---------------------------------------------------------------------------------------------------------------
// The uncertain parameters

const std::vector<UncertainParameter>& uncertain_parameters() {
  static const std::vector<UncertainParameter> p = config::load_uncertainty(config::default_uncertainty_file());
  return p;
}

config::Overrides parameter_overrides(const std::vector<UncertainParameter>& params,
                                      const std::vector<double>& values) {
  if (values.size() != params.size()) {
    throw Error(fmt::format("parameter values: {} given for {} parameters", values.size(), params.size()));
  }
  config::Overrides out;
  for (std::size_t i = 0; i < params.size(); ++i) {
    std::string text = value_text(values[i]);
    if (params[i].repeat > 1) {
      std::string list = "[";
      for (int k = 0; k < params[i].repeat; ++k) list += (k > 0 ? ", " : "") + text;
      text = list + "]";
    }
    out.push_back({params[i].key, text});
  }
  return out;
}

// ---------------------------------------------------------------------------------------------------------------
// The figures and the discrepancy

const char* to_string(FigureGroup g) noexcept {
  switch (g) {
    case FigureGroup::kSine: return "sine";
    case FigureGroup::kStep: return "step";
    case FigureGroup::kResistance: return "resistance";
  }
  return "?";
}

double figure_error(double ours, double paper, bool upper_bound, bool percent_change) {
  double e = kErrorCap;
  if (percent_change) {
    const double ro = 1.0 + ours / 100.0, rp = 1.0 + paper / 100.0;
    if (std::isfinite(ro) && ro > 0.0 && rp > 0.0) e = std::log(ro / rp) / kLog13;
  } else if (upper_bound) {
    if (std::isfinite(ours)) e = ours <= paper ? 0.0 : std::log(ours / paper) / kLog13;
  } else if (std::isfinite(ours) && ours > 0.0 && paper > 0.0) {
    e = std::log(ours / paper) / kLog13;
  }
  if (!std::isfinite(e)) e = kErrorCap;
  return std::clamp(e, -kErrorCap, kErrorCap);
}

std::vector<FigureCompare> compare_to_paper(const ReproduceResult& r, const std::string& c) {
  const PaperBaseline& p = paper_baseline();
  std::vector<FigureCompare> out;
  auto add = [&out](std::string name, FigureGroup g, double paper, double ours, bool bound = false,
                    bool pct = false) {
    FigureCompare f;
    f.name = std::move(name);
    f.group = g;
    f.paper = paper;
    f.ours = ours;
    f.upper_bound = bound;
    f.percent_change = pct;
    f.error = figure_error(ours, paper, bound, pct);
    out.push_back(std::move(f));
  };
  auto sine = [&add](const std::string& who, const TrackingMetrics& m, const std::array<double, 3>& me,
                     const std::array<double, 3>& ae, const std::array<double, 2>& ame,
                     const std::array<double, 2>& aae) {
    for (std::size_t i = 0; i < 3; ++i) {
      add(fmt::format("{}: actuator {} ME [mm]", who, i + 1), FigureGroup::kSine, me[i], m.actuator_me_mm[i]);
    }
    for (std::size_t i = 0; i < 3; ++i) {
      add(fmt::format("{}: actuator {} AE [mm]", who, i + 1), FigureGroup::kSine, ae[i], m.actuator_ae_mm[i]);
    }
    for (std::size_t i = 0; i < 2; ++i) {
      add(fmt::format("{}: {} ME [deg]", who, i == 0 ? "theta" : "phi"), FigureGroup::kSine, ame[i],
          m.angle_me_deg[i]);
    }
    for (std::size_t i = 0; i < 2; ++i) {
      add(fmt::format("{}: {} AE [deg]", who, i == 0 ? "theta" : "phi"), FigureGroup::kSine, aae[i],
          m.angle_ae_deg[i]);
    }
  };
  if (const RunRecord* run = r.find(Experiment::kSineNoSubject, c)) {
    sine("no subject", run->tracking, p.actuator_me_mm, p.actuator_ae_mm, p.angle_me_deg, p.angle_ae_deg);
  }
  for (std::size_t s = 0; s < 5; ++s) {
    if (const RunRecord* run = r.find(Experiment::kSineSubject, c, static_cast<int>(s + 1))) {
      sine(fmt::format("subject {}", s + 1), run->tracking, p.subject_actuator_me_mm[s], p.subject_actuator_ae_mm[s],
           p.subject_angle_me_deg[s], p.subject_angle_ae_deg[s]);
    }
  }
  if (const RunRecord* run = r.find(Experiment::kStep, c); run && run->step) {
    double first = 0.0, steady = 0.0, delay = 0.0;
    for (const auto& a : run->step->actuator) {
      first = std::max(first, a.first_in_band_s);
      steady = std::max(steady, a.steady_max_error);
      delay = std::max(delay, a.delay_s);
    }
    add("step: response time (first in the band, slowest actuator) [s]", FigureGroup::kStep, p.step_response_time_s,
        first);
    add("step: steady-state max error (worst actuator) [mm]", FigureGroup::kStep, p.step_steady_max_error_mm, steady);
    add("step: delay (slowest actuator), paper: below [s]", FigureGroup::kStep, p.step_delay_below_s, delay, true);
  }
  if (const RunRecord* run = r.find(Experiment::kDisturbance, c); run && run->phases.size() >= 4) {
    const auto& ph = run->phases;
    add("resistance: phase ii max error [mm]", FigureGroup::kResistance, p.phase2_max_error_mm,
        ph[1].metrics.max_error);
    add("resistance: phase ii recovery time [s]", FigureGroup::kResistance, p.phase2_recovery_time_s,
        ph[1].metrics.recovery_time_s);
    add("resistance: ii -> iii max error change [%]", FigureGroup::kResistance, p.change23_max_error_pct,
        percent_change(ph[1].metrics.max_error, ph[2].metrics.max_error), false, true);
    add("resistance: ii -> iii recovery time change [%]", FigureGroup::kResistance, p.change23_recovery_pct,
        percent_change(ph[1].metrics.recovery_time_s, ph[2].metrics.recovery_time_s), false, true);
    add("resistance: iii -> iv max error change [%]", FigureGroup::kResistance, p.change34_max_error_pct,
        percent_change(ph[2].metrics.max_error, ph[3].metrics.max_error), false, true);
    add("resistance: iii -> iv recovery time change [%]", FigureGroup::kResistance, p.change34_recovery_pct,
        percent_change(ph[2].metrics.recovery_time_s, ph[3].metrics.recovery_time_s), false, true);
  }
  return out;
}

Discrepancy discrepancy(const std::vector<FigureCompare>& figures) {
  Discrepancy d;
  std::array<double, 3> ss{};
  std::array<int, 3> n{};
  for (const auto& f : figures) {
    const auto g = static_cast<std::size_t>(f.group);
    ss[g] += f.error * f.error;
    ++n[g];
    d.within += std::abs(f.error) <= 1.0;
    ++d.figures;
  }
  std::array<double, 3> rms{};
  double total = 0.0;
  int groups = 0;
  for (std::size_t g = 0; g < 3; ++g) {
    rms[g] = n[g] > 0 ? std::sqrt(ss[g] / n[g]) : kNaN;
    if (n[g] > 0) {
      total += ss[g] / n[g];
      ++groups;
    }
  }
  d.sine = rms[0];
  d.step = rms[1];
  d.resistance = rms[2];
  d.total = groups > 0 ? std::sqrt(total / groups) : kNaN;
  return d;
}

// ---------------------------------------------------------------------------------------------------------------
// Intervals

Interval interval_of(std::vector<double> v) {
  const Distribution d = distribution(std::move(v));  // the studies' percentiles
  Interval out;
  out.median = d.median;
  out.p05 = d.p05;
  out.p95 = d.p95;
  out.n = d.n;
  return out;
}

// ---------------------------------------------------------------------------------------------------------------
// The calibration

void validate(const CalibrationOptions& o) {
  std::vector<Problem> problems;
  if (o.target != "paper-bs-smc") problems.push_back({"", "--target", o.target, "paper-bs-smc"});
  if (o.out_dir.empty()) problems.push_back({"", "--out", "", "an output directory"});
  if (!(10 <= o.sets && o.sets <= 100000)) problems.push_back({"", "--sets", std::to_string(o.sets), "10 .. 100000"});
  if (o.parts > 0 && (o.part >= o.parts || o.parts > o.sets + 1)) {
    problems.push_back({"", "--part", fmt::format("{}/{}", o.part, o.parts),
                        fmt::format("I/C with I < C <= --sets + 1 ({})", o.sets + 1)});
  }
  if (!(o.accept_fraction > 0.0 && o.accept_fraction <= 1.0)) {
    problems.push_back({"", "--accept", value_text(o.accept_fraction), "a fraction in (0, 1]"});
  }
  if (o.seed < 1 || o.seed + o.sets > kMaxSeed) {
    problems.push_back({"", "--seed", std::to_string(o.seed), fmt::format("1 .. {}", kMaxSeed - o.sets)});
  }
  for (const auto& p : o.parameters) {
    if (!(std::isfinite(p.from) && std::isfinite(p.to) && p.from < p.to && (!p.log_scale || p.from > 0.0)) ||
        p.repeat < 1 || p.key.empty()) {
      problems.push_back({"", "parameters." + p.key, fmt::format("[{}, {}]", p.from, p.to),
                          "a finite range from < to (from > 0 on a log scale) and at least one element"});
    }
  }
  if (!problems.empty()) throw Error(std::move(problems));
}

namespace {

ReproduceOptions bs_smc_runs(const CalibrationOptions& o) {
  ReproduceOptions r;
  r.controllers = {"bs-smc"};
  r.scenario_dir = o.scenario_dir;
  r.overrides = o.overrides;
  r.write_logs = false;
  r.figures = false;
  r.jobs = 1;  // one robot per thread
  r.out_dir = ".";
  return r;
}

nlohmann::json interval_json(const Interval& i) { return {{"median", i.median}, {"p05", i.p05}, {"p95", i.p95}}; }

nlohmann::json discrepancy_json(const Discrepancy& d) {
  return {{"total", d.total}, {"sine", d.sine}, {"step", d.step}, {"resistance", d.resistance},
          {"within_30pct", d.within}, {"figures", d.figures}};
}

nlohmann::json parameters_json(const std::vector<UncertainParameter>& ps) {
  nlohmann::json a = nlohmann::json::array();
  for (const auto& p : ps) {
    a.push_back({{"key", p.key}, {"range", {p.from, p.to}}, {"log_scale", p.log_scale}, {"elements", p.repeat},
                 {"unit", p.unit}, {"source", p.source}});
  }
  return a;
}

std::string fixed(double v, int digits = 2) {
  return std::isfinite(v) ? fmt::format("{:.{}f}", v, digits) : std::string("-");
}
std::string interval_text(const Interval& i, int digits = 2) {
  return fmt::format("{} [{}, {}]", fixed(i.median, digits), fixed(i.p05, digits), fixed(i.p95, digits));
}

struct FigureSummary {
  const FigureCompare* shipped = nullptr;
  Interval sample;
  double within_fraction = 0.0;  // of the sample, |error| <= 1
  bool covered = false;
};

// Each figure over the accepted sets (the figures are in the same order for every robot: the same experiments).
std::vector<FigureSummary> summarise_figures(const CalibrationResult& r) {
  std::vector<FigureSummary> out(r.shipped.figures.size());
  for (std::size_t f = 0; f < out.size(); ++f) {
    std::vector<double> vals;
    int within = 0;
    for (std::size_t i : r.accepted) {
      const auto& fig = r.sets[i].figures;
      if (f < fig.size()) {
        vals.push_back(fig[f].ours);
        within += std::abs(fig[f].error) <= 1.0;
      }
    }
    out[f].shipped = &r.shipped.figures[f];
    out[f].sample = interval_of(vals);
    out[f].within_fraction = vals.empty() ? 0.0 : static_cast<double>(within) / static_cast<double>(vals.size());
    const double paper = r.shipped.figures[f].paper;
    out[f].covered = FigureInterval{r.shipped.figures[f].name, paper, out[f].sample, r.shipped.figures[f].upper_bound}
                         .covers();
  }
  return out;
}

double group_of(const Discrepancy& d, FigureGroup g) {
  return g == FigureGroup::kSine ? d.sine : g == FigureGroup::kStep ? d.step : d.resistance;
}

std::string render_calibration_report(const CalibrationResult& r, const std::vector<FigureSummary>& figs) {
  const auto& o = r.options;
  std::string s = "# Calibration of the simulated robot against the paper's BS-SMC figures\n\n";
  s += fmt::format(
      "{} robots drawn by a Latin hypercube over the ranges below (seed {}), each run with BS-SMC (its gains as "
      "calibrated) through the paper's experiments; the {} closest to the paper's figures are the calibrated sample "
      "(rejection ABC, uniform priors, tolerance: discrepancy <= {:.3f}). {:.0f} s on {} threads. "
      "docs/calibration.md describes the method.\n\n",
      r.sets.size(), o.seed, r.accepted.size(), r.tolerance, r.wall_s,
      o.jobs == 0 ? std::max(1u, std::thread::hardware_concurrency()) : o.jobs);
  s += "**The discrepancy**: each figure's error is ln(ours / paper) / ln 1.3 (|error| <= 1: within a factor 1.3, -23 % to +30 %; a "
       "phase-to-phase change compares 1 + change; the step's delay only counts above the paper's bound), each "
       "capped at 5; the root mean square per group (sine, step, resistance), and over all with the groups "
       "weighted equally.\n\n";
  s += "## The parameters: ranges, sources, and the calibrated sample\n\n";
  s += "| parameter | range (prior, uniform" " or log-uniform) | sample: median [5 %, 95 %] | source of the range |\n";
  s += "|---|---|---|---|\n";
  for (std::size_t k = 0; k < r.parameters.size(); ++k) {
    const auto& p = r.parameters[k];
    std::vector<double> v;
    for (std::size_t i : r.accepted) v.push_back(r.sets[i].values[k]);
    s += fmt::format("| `{}` [{}] | {:g} .. {:g}{} | {} | {} |\n", p.key, p.unit, p.from, p.to,
                     p.log_scale ? " (log)" : "", interval_text(interval_of(v), 3), p.source);
  }
  s += "\n## The discrepancy\n\n| robots | total | sine | step | resistance | figures within a factor 1.3 |\n";
  s += "|---|---|---|---|---|---|\n";
  auto drow = [&s](const std::string& who, const Discrepancy& d, const std::string& within) {
    s += fmt::format("| {} | {} | {} | {} | {} | {} |\n", who, fixed(d.total), fixed(d.sine), fixed(d.step),
                     fixed(d.resistance), within);
  };
  drow("the shipped robot (config/, seed " + std::to_string(o.overrides.seed.value_or(1)) + ")", r.shipped.discrepancy,
       fmt::format("{} of {}", r.shipped.discrepancy.within, r.shipped.discrepancy.figures));
  if (!r.accepted.empty()) {
    const Discrepancy& b = r.sets[r.accepted.front()].discrepancy;
    drow("the closest robot drawn", b, fmt::format("{} of {}", b.within, b.figures));
    std::vector<double> within;
    for (std::size_t i : r.accepted) within.push_back(r.sets[i].discrepancy.within);
    const Interval w = interval_of(within);
    drow("the sample's worst (the tolerance)", r.sets[r.accepted.back()].discrepancy,
         fmt::format("median {:.0f} of {}", w.median, b.figures));
  }
  std::size_t finished = 0;
  for (const auto& set : r.sets) finished += set.completed;
  std::map<std::string, int> rules;
  for (const auto& set : r.sets) {
    if (!set.completed) ++rules[set.stopped_by];
  }
  std::string by;
  for (const auto& [rule, count] : rules) by += fmt::format("{}{} on {}", by.empty() ? "" : ", ", rule, count);
  s += fmt::format("\n{} of the {} robots finished every run; the supervisor stopped BS-SMC on the others ({}), "
                   "which are not kept (the paper's BS-SMC finished every experiment).\n",
                   finished, r.sets.size(), by.empty() ? "none" : by);
  s += "\n## Groups alone and together\n\n";
  s += "What the robots that finished can reach for each group alone, against what the sample (fitted to all at once) "
       "reaches: a group whose best alone is far better than the sample's is one the sample gives up for the "
       "others.\n\n| group | best robot for this group alone: its error | that robot's total | the sample's "
       "median error for this group |\n|---|---|---|---|\n";
  for (FigureGroup g : {FigureGroup::kSine, FigureGroup::kStep, FigureGroup::kResistance}) {
    std::size_t best = r.sets.size();
    for (std::size_t i = 0; i < r.sets.size(); ++i) {
      if (!r.sets[i].completed) continue;
      const double v = group_of(r.sets[i].discrepancy, g);
      if (std::isfinite(v) && (best == r.sets.size() || v < group_of(r.sets[best].discrepancy, g))) best = i;
    }
    if (best == r.sets.size()) continue;
    std::vector<double> v;
    for (std::size_t i : r.accepted) v.push_back(group_of(r.sets[i].discrepancy, g));
    s += fmt::format("| {} | {} | {} | {} |\n", to_string(g), fixed(group_of(r.sets[best].discrepancy, g)),
                     fixed(r.sets[best].discrepancy.total), fixed(interval_of(v).median));
  }
  int covered = 0;
  for (const auto& f : figs) covered += f.covered;
  s += fmt::format("\n## The figures\n\nThe sample's 90 % range covers {} of the {} published BS-SMC figures.\n\n",
                   covered, figs.size());
  s += "| figure | paper | shipped robot | sample: median [5 %, 95 %] | sample within a factor 1.3 | covered |\n";
  s += "|---|---|---|---|---|---|\n";
  for (const auto& f : figs) {
    s += fmt::format("| {} | {}{:g} | {} | {} | {:.0f} % | {} |\n", f.shipped->name, f.shipped->upper_bound ? "< " : "",
                     f.shipped->paper, fixed(f.shipped->ours), interval_text(f.sample), 100.0 * f.within_fraction,
                     f.covered ? "yes" : (f.sample.p05 > f.shipped->paper ? "no: above" : "no: below"));
  }
  return s;
}

std::string render_calibration_json(const CalibrationResult& r, const std::vector<FigureSummary>& figs) {
  nlohmann::json j;
  const auto& o = r.options;
  j["target"] = o.target;
  j["method"] = "rejection ABC: Latin hypercube over uniform (log-uniform) priors, the closest accept_fraction kept";
  j["options"] = {{"sets", o.sets}, {"accept_fraction", o.accept_fraction}, {"seed", o.seed}};
  j["parameters"] = parameters_json(r.parameters);
  j["tolerance"] = r.tolerance;
  j["wall_s"] = r.wall_s;
  j["shipped"] = {{"discrepancy", discrepancy_json(r.shipped.discrepancy)}, {"completed", r.shipped.completed}};
  nlohmann::json sets = nlohmann::json::array();
  for (const auto& s : r.sets) {
    nlohmann::json v = nlohmann::json::object();
    for (std::size_t k = 0; k < r.parameters.size(); ++k) v[r.parameters[k].key] = s.values[k];
    sets.push_back({{"values", v}, {"seed", s.seed}, {"discrepancy", discrepancy_json(s.discrepancy)},
                    {"completed", s.completed}, {"stopped_by", s.stopped_by}, {"accepted", s.accepted}});
  }
  j["sets"] = sets;
  j["accepted"] = r.accepted;
  nlohmann::json fj = nlohmann::json::array();
  int covered = 0;
  for (const auto& f : figs) {
    covered += f.covered;
    fj.push_back({{"name", f.shipped->name}, {"group", to_string(f.shipped->group)}, {"paper", f.shipped->paper},
                  {"upper_bound", f.shipped->upper_bound}, {"shipped", f.shipped->ours},
                  {"sample", interval_json(f.sample)}, {"within_30pct_fraction", f.within_fraction},
                  {"covered", f.covered}});
  }
  j["figures"] = fj;
  j["covered"] = {{"figures", covered}, {"of", figs.size()}};
  return j.dump(2) + "\n";
}

std::string render_sample_json(const CalibrationResult& r) {
  nlohmann::json j;
  j["target"] = r.options.target;
  j["tolerance"] = r.tolerance;
  j["parameters"] = parameters_json(r.parameters);
  nlohmann::json robots = nlohmann::json::array();
  for (std::size_t i : r.accepted) {
    const auto& s = r.sets[i];
    nlohmann::json ov = nlohmann::json::object();
    for (const auto& x : parameter_overrides(r.parameters, s.values)) ov[x.key] = x.value;
    robots.push_back({{"seed", s.seed}, {"discrepancy", s.discrepancy.total}, {"overrides", ov}});
  }
  j["robots"] = robots;
  return j.dump(2) + "\n";
}

CalibrationSet evaluate(const ReproduceOptions& base, const config::Overrides& overrides, std::uint64_t seed,
                        const runtime::ControllerMaker& maker) {
  ReproduceOptions ro = base;
  ro.model_overrides = overrides;
  if (seed != 0) ro.overrides.seed = seed;
  const ReproduceResult res = run_experiments(ro, maker);
  CalibrationSet s;
  s.seed = seed;
  s.figures = compare_to_paper(res, "bs-smc");
  s.discrepancy = discrepancy(s.figures);
  for (const auto& run : res.runs) {
    if (!run.completed && s.completed) s.stopped_by = run.supervisor.rule;
    s.completed = s.completed && run.completed;
  }
  return s;
}

constexpr const char* kProgressFile = "robots.jsonl";

// What decides the robots a calibration draws and what each one gives: a progress file is resumed only by a
// calibration with the same (the accepted fraction is not among them: it only selects).
nlohmann::json progress_fingerprint(const CalibrationResult& r, const ReproduceOptions& base) {
  const auto& o = r.options;
  nlohmann::json ov = nlohmann::json::object();
  if (base.overrides.periods) ov["periods"] = *base.overrides.periods;
  if (base.overrides.frequency_hz) ov["frequency_hz"] = *base.overrides.frequency_hz;
  if (base.overrides.seed) ov["seed"] = *base.overrides.seed;
  return {{"target", o.target}, {"sets", o.sets}, {"seed", o.seed}, {"parameters", parameters_json(r.parameters)},
          {"scenarios", o.scenario_dir}, {"overrides", ov}};
}

nlohmann::json set_line(std::size_t k, const CalibrationSet& s) {
  nlohmann::json figs = nlohmann::json::array();
  for (const auto& f : s.figures) {
    figs.push_back({{"name", f.name}, {"group", static_cast<int>(f.group)}, {"paper", f.paper}, {"ours", f.ours},
                    {"upper_bound", f.upper_bound}, {"percent_change", f.percent_change}, {"error", f.error}});
  }
  return {{"k", k}, {"seed", s.seed}, {"values", s.values}, {"completed", s.completed},
          {"stopped_by", s.stopped_by}, {"figures", figs}};
}

// A NaN figure is written as null by nlohmann::json: read back as NaN.
double number_or_nan(const nlohmann::json& j) {
  return j.is_number() ? j.get<double>() : std::numeric_limits<double>::quiet_NaN();
}

CalibrationSet set_of_line(const nlohmann::json& j) {
  CalibrationSet s;
  s.seed = j.at("seed").get<std::uint64_t>();
  s.values = j.at("values").get<std::vector<double>>();
  s.completed = j.at("completed").get<bool>();
  s.stopped_by = j.at("stopped_by").get<std::string>();
  for (const auto& f : j.at("figures")) {
    FigureCompare c;
    c.name = f.at("name").get<std::string>();
    c.group = static_cast<FigureGroup>(f.at("group").get<int>());
    c.paper = number_or_nan(f.at("paper"));
    c.ours = number_or_nan(f.at("ours"));
    c.upper_bound = f.at("upper_bound").get<bool>();
    c.percent_change = f.at("percent_change").get<bool>();
    c.error = number_or_nan(f.at("error"));
    s.figures.push_back(std::move(c));
  }
  s.discrepancy = discrepancy(s.figures);
  return s;
}

// The robots an interrupted calibration finished, from DIR/robots.jsonl: index k -> its set (0: the shipped robot).
// A last line cut short by the kill is left out; any other damage, or another calibration's file, is an error.
std::vector<std::optional<CalibrationSet>> resume_progress(const std::string& file, const nlohmann::json& fingerprint,
                                                           std::size_t count) {
  std::vector<std::optional<CalibrationSet>> done(count);
  std::ifstream in(file);
  std::string line;
  std::vector<std::string> lines;
  while (std::getline(in, line)) lines.push_back(line);
  const auto refuse = [&](std::size_t at, const std::string& why) {
    return Error(Problem{file, "", "", "the progress of an interrupted calibration with the same options (or "
                                       "--overwrite to start again)", static_cast<int>(at + 1), why});
  };
  if (lines.empty()) return done;
  nlohmann::json head;
  try {
    head = nlohmann::json::parse(lines[0]);
  } catch (const std::exception&) {
    if (lines.size() == 1) return done;  // killed while writing its first line
    throw refuse(0, "its first line is not JSON");
  }
  if (!head.is_object() || !head.contains("calibration") || head["calibration"] != fingerprint) {
    throw refuse(0, "it is another calibration's (its options, scenarios or ranges differ)");
  }
  for (std::size_t i = 1; i < lines.size(); ++i) {
    try {
      const nlohmann::json j = nlohmann::json::parse(lines[i]);
      const auto k = j.at("k").get<std::size_t>();
      if (k >= count) throw refuse(i, fmt::format("robot {} is beyond the calibration's {}", k, count - 1));
      done[k] = set_of_line(j);
    } catch (const Error&) {
      throw;
    } catch (const std::exception& e) {
      if (i + 1 == lines.size()) break;  // the line the kill cut short
      throw refuse(i, std::string("a robot's line cannot be read: ") + e.what());
    }
  }
  return done;
}

std::string shard_file(const std::string& dir, std::size_t part) {
  return (fs::path(dir) / "shards" / fmt::format("robots-{}.jsonl", part)).string();
}

// The journals a whole calibration takes its finished robots from: its own and every array task's.
std::vector<std::string> journals_of(const std::string& dir) {
  std::vector<std::string> files;
  std::error_code ec;
  if (fs::is_regular_file(fs::path(dir) / kProgressFile, ec)) files.push_back((fs::path(dir) / kProgressFile).string());
  std::vector<std::string> shards;
  for (const auto& e : fs::directory_iterator(fs::path(dir) / "shards", ec)) {
    const std::string name = e.path().filename().string();
    if (name.rfind("robots-", 0) == 0 && e.path().extension() == ".jsonl") shards.push_back(e.path().string());
  }
  std::sort(shards.begin(), shards.end());
  files.insert(files.end(), shards.begin(), shards.end());
  return files;
}

// A journal's text: its first line, then one line per finished robot.
void rewrite_journal(const std::string& file, const nlohmann::json& fingerprint,
                     const std::vector<std::optional<CalibrationSet>>& finished, std::size_t part, std::size_t parts) {
  std::string text = nlohmann::json{{"calibration", fingerprint}}.dump() + "\n";
  for (std::size_t k = 0; k < finished.size(); ++k) {
    if (finished[k] && (parts == 0 || k % parts == part)) text += set_line(k, *finished[k]).dump() + "\n";
  }
  write_file(file + ".tmp", text);  // then renamed: a kill now leaves the old file or the new one
  std::error_code ec;
  fs::rename(file + ".tmp", file, ec);
  if (ec) throw Error(Problem{file, "", "", "", 0, "cannot be replaced: " + ec.message()});
}

}  // namespace

CalibrationResult calibrate(const CalibrationOptions& options, const runtime::ControllerMaker& maker,
                            const ReproduceProgress& progress) {
  validate(options);
  const auto t0 = std::chrono::steady_clock::now();
  CalibrationResult r;
  r.options = options;
  r.parameters = options.parameters.empty() ? uncertain_parameters() : options.parameters;
  const CalibrationOptions& o = r.options;
  const ReproduceOptions base = bs_smc_runs(o);
  validate(base);
  load_experiment_scenarios(base.scenario_dir, base.subjects, base.overrides);  // bad scenarios fail at once

  // Each finished robot is appended to DIR/robots.jsonl as it ends (an array task's: DIR/shards/robots-I.jsonl), so
  // that a killed calibration loses only the robots it was running: run again into the same DIR, it runs only the
  // others (the same robots, the same result), taking the array tasks' robots too.
  const bool part_run = o.parts > 0;
  const std::string progress_file =
      part_run ? shard_file(o.out_dir, o.part) : (fs::path(o.out_dir) / kProgressFile).string();
  const nlohmann::json fingerprint = progress_fingerprint(r, base);
  std::error_code ec;
  std::vector<std::optional<CalibrationSet>> finished(o.sets + 1);
  if (part_run) {
    fs::create_directories(fs::path(o.out_dir) / "shards", ec);
    if (ec) throw Error(Problem{o.out_dir, "", "", "", 0, "cannot create shards/: " + ec.message()});
    if (fs::is_regular_file(progress_file, ec)) finished = resume_progress(progress_file, fingerprint, o.sets + 1);
  } else {
    const std::vector<std::string> journals = journals_of(o.out_dir);
    const bool resuming = !o.overwrite && !journals.empty() && !fs::exists(fs::path(o.out_dir) / "calibration.json", ec);
    if (resuming) {
      for (const auto& f : journals) {
        auto more = resume_progress(f, fingerprint, o.sets + 1);
        for (std::size_t k = 0; k < more.size(); ++k) {
          if (more[k] && !finished[k]) finished[k] = std::move(more[k]);
        }
      }
    } else {
      prepare_output_dir(o.out_dir, {"report.md", "calibration.json", "sample.json", "robots.jsonl*", "shards", "slurm"},
                         o.overwrite);
    }
  }
  rewrite_journal(progress_file, fingerprint, finished, o.part, o.parts);
  std::ofstream journal(progress_file, std::ios::app);
  if (!journal) throw Error(Problem{progress_file, "", "", "", 0, std::string("cannot be written: ") + std::strerror(errno)});

  const auto design = unit_samples("latin-hypercube", o.sets, r.parameters.size(), o.seed);
  r.sets.resize(o.sets);
  std::vector<std::size_t> pending;
  for (std::size_t k = 0; k <= o.sets; ++k) {
    if (!finished[k]) {
      if (!part_run || k % o.parts == o.part) pending.push_back(k);
    } else if (k == 0) {
      r.shipped = std::move(*finished[k]);
    } else {
      r.sets[k - 1] = std::move(*finished[k]);
    }
  }
  r.resumed = static_cast<std::size_t>(std::count_if(finished.begin(), finished.end(),
                                                      [](const auto& f) { return f.has_value(); }));
  r.ran = pending.size();
  std::mutex m;
  std::size_t done = r.resumed;
  // Index 0 is the shipped robot; robot i (from 1) the design's point i - 1 with seed o.seed + i - 1.
  parallel_for(pending.size(), o.jobs, [&](std::size_t j) {
    const std::size_t k = pending[j];
    CalibrationSet s;
    if (k == 0) {
      s = evaluate(base, {}, 0, maker);
    } else {
      std::vector<double> values(r.parameters.size());
      for (std::size_t d = 0; d < values.size(); ++d) values[d] = r.parameters[d].at(design[k - 1][d]);
      s = evaluate(base, parameter_overrides(r.parameters, values), o.seed + k - 1, maker);
      s.values = std::move(values);
    }
    std::lock_guard<std::mutex> lock(m);
    journal << set_line(k, s).dump() << '\n' << std::flush;
    (k == 0 ? r.shipped : r.sets[k - 1]) = std::move(s);
    if (progress) progress(++done, o.sets + 1, k == 0 ? "the shipped robot" : fmt::format("robot {}", k));
  });
  if (!journal) throw Error(Problem{progress_file, "", "", "", 0, "could not be written to the end (disk full?)"});
  if (part_run) {
    r.part_only = true;
    r.wall_s = seconds_since(t0);
    return r;
  }

  // The closest robots the supervisor let finish every run (the paper's BS-SMC finished every experiment).
  std::vector<std::size_t> order;
  for (std::size_t i = 0; i < r.sets.size(); ++i) {
    if (r.sets[i].completed && std::isfinite(r.sets[i].discrepancy.total)) order.push_back(i);
  }
  std::stable_sort(order.begin(), order.end(), [&r](std::size_t a, std::size_t b) {
    return r.sets[a].discrepancy.total < r.sets[b].discrepancy.total;
  });
  const auto want = std::max(kMinAccepted, static_cast<std::size_t>(std::ceil(o.accept_fraction *
                                                                               static_cast<double>(o.sets))));
  if (order.size() < kMinAccepted) {
    throw Error(fmt::format("calibrate: only {} of {} robots finished every run (the supervisor stopped BS-SMC on "
                            "the others, report.md is not written); at least {} are needed: draw more robots "
                            "(--sets)",
                            order.size(), o.sets, kMinAccepted));
  }
  order.resize(std::min(want, order.size()));
  r.accepted = order;
  for (std::size_t i : r.accepted) r.sets[i].accepted = true;
  r.tolerance = r.sets[r.accepted.back()].discrepancy.total;
  r.wall_s = seconds_since(t0);

  const auto figs = summarise_figures(r);
  r.report_path = (fs::path(o.out_dir) / "report.md").string();
  r.json_path = (fs::path(o.out_dir) / "calibration.json").string();
  r.sample_path = (fs::path(o.out_dir) / "sample.json").string();
  r.json = render_calibration_json(r, figs);
  write_file(r.sample_path, render_sample_json(r));
  write_file(r.json_path, r.json);
  if (!o.json_path.empty()) write_file(o.json_path, r.json);
  write_file(r.report_path, render_calibration_report(r, figs));
  journal.close();
  fs::remove(progress_file, ec);  // every robot is in calibration.json now
  fs::remove_all(fs::path(o.out_dir) / "shards", ec);
  return r;
}

std::string calibration_shard_file(const std::string& dir, std::size_t part) { return shard_file(dir, part); }

CalibrationSubmission submit_calibration_slurm(const CalibrationOptions& options, const CalibrationSlurm& slurm) {
  validate(options);
  std::vector<Problem> problems;
  if (options.parts > 0) problems.push_back({"", "--part", fmt::format("{}/{}", options.part, options.parts), "no --part with --slurm"});
  if (!(1 <= slurm.robots_per_job && slurm.robots_per_job <= 100000)) {
    problems.push_back({"", "--robots-per-job", std::to_string(slurm.robots_per_job), "1 to 100000"});
  }
  if (!options.parameters.empty() && options.ranges_file.empty()) {
    problems.push_back({"", "--ranges", "", "the ranges as a file (the array tasks read it)"});
  }
  if (options.overrides.seed || options.overrides.frequency_hz) {
    problems.push_back({"", "overrides", "", "only --periods among the experiments' overrides (the array tasks' "
                                             "command line has no other)"});
  }
  if (!problems.empty()) throw Error(std::move(problems));
  CalibrationResult r;
  r.options = options;
  r.parameters = options.parameters.empty() ? uncertain_parameters() : options.parameters;
  const ReproduceOptions base = bs_smc_runs(options);
  validate(base);
  load_experiment_scenarios(base.scenario_dir, base.subjects, base.overrides);
  const fs::path dir = fs::absolute(options.out_dir).lexically_normal();
  std::error_code ec;
  const std::vector<std::string> journals = journals_of(dir.string());
  if (!options.overwrite && !journals.empty() && !fs::exists(dir / "calibration.json", ec)) {
    const nlohmann::json fingerprint = progress_fingerprint(r, base);
    for (const auto& f : journals) (void)resume_progress(f, fingerprint, options.sets + 1);  // the same calibration
  } else {
    prepare_output_dir(dir.string(), {"report.md", "calibration.json", "sample.json", "robots.jsonl*", "shards", "slurm"},
                       options.overwrite);
  }
  fs::create_directories(dir / "slurm", ec);
  fs::create_directories(dir / "shards", ec);
  const std::size_t robots = options.sets + 1, k = slurm.robots_per_job, chunks = (robots + k - 1) / k;
  SlurmArrayJob job;
  job.comment = fmt::format("softankle calibrate: {} robots, about {} per array task (docs/calibration.md)", robots, k);
  job.name = "softankle-calibrate";
  job.array = chunks > 1 ? fmt::format("0-{}", chunks - 1) : "0";
  if (slurm.max_parallel > 0) job.array += fmt::format("%{}", slurm.max_parallel);
  job.output = (dir / "slurm" / "%A_%a.out").string();
  job.partition = slurm.partition;
  std::string args = fmt::format("calibrate --target {} --sets {} --seed {}", shell_quote(options.target), options.sets,
                                 options.seed);
  if (options.overrides.periods) args += fmt::format(" --periods {}", *options.overrides.periods);
  if (!options.scenario_dir.empty()) args += " --scenarios " + shell_quote(fs::absolute(options.scenario_dir).string());
  if (!options.ranges_file.empty()) args += " --ranges " + shell_quote(fs::absolute(options.ranges_file).string());
  // Array task I runs the robots I, I + C, I + 2C, ... (the shipped one is robot 0).
  job.body = fmt::format("C={}\nexec {} {} --out {} --part \"$SLURM_ARRAY_TASK_ID/$C\" --jobs 1 --quiet\n", chunks,
                         shell_quote(slurm.softankle.empty() ? self_path() : slurm.softankle), args,
                         shell_quote(dir.string()));
  int number = 1;
  while (fs::exists(dir / "slurm" / fmt::format("calibrate-{}.sbatch", number), ec)) ++number;
  CalibrationSubmission out;
  out.script = (dir / "slurm" / fmt::format("calibrate-{}.sbatch", number)).string();
  out.job_id = submit_slurm_array(job, out.script, slurm.sbatch);
  out.array_tasks = chunks;
  return out;
}

// ---------------------------------------------------------------------------------------------------------------
// The sample, and the reproduction over it

std::string shipped_calibration_dir() { return config::config_path("calibration"); }

CalibrationSample load_calibration_sample(const std::string& dir_or_file) {
  CalibrationSample s;
  std::error_code ec;
  s.file = fs::is_directory(dir_or_file, ec) ? (fs::path(dir_or_file) / "sample.json").string() : dir_or_file;
  std::string text;
  InputFileError why;
  if (!read_input_file(s.file, "JSON", kMaxYamlFileBytes * 16, &text, &why)) {
    throw Error(Problem{s.file, "", "", why.expected + " (the sample.json that softankle calibrate writes)", 0,
                        why.what});
  }
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(text);
  } catch (const std::exception& e) {
    throw Error(Problem{s.file, "", "", "JSON", 0, std::string("not JSON: ") + e.what()});
  }
  if (!j.is_object() || !j.contains("robots") || !j["robots"].is_array() || j["robots"].empty()) {
    throw Error(Problem{s.file, "robots", "", "a non-empty list of robots, each {seed, overrides}"});
  }
  std::vector<Problem> problems;
  for (std::size_t i = 0; i < j["robots"].size(); ++i) {
    const auto& rj = j["robots"][i];
    const std::string where = fmt::format("robots[{}]", i);
    CalibrationSample::Robot robot;
    if (!rj.is_object() || !rj.contains("seed") || !rj["seed"].is_number_unsigned() || rj["seed"].get<std::uint64_t>() < 1 ||
        rj["seed"].get<std::uint64_t>() > kMaxSeed - 100 * kSeedStride) {
      problems.push_back({s.file, where + ".seed", rj.is_object() && rj.contains("seed") ? rj["seed"].dump() : "",
                          fmt::format("a whole number in 1 .. {}", kMaxSeed - 100 * kSeedStride)});
      continue;
    }
    robot.seed = rj["seed"].get<std::uint64_t>();
    if (!rj.contains("overrides") || !rj["overrides"].is_object()) {
      problems.push_back({s.file, where + ".overrides", "", "an object of override keys and their YAML values"});
      continue;
    }
    for (const auto& [k, v] : rj["overrides"].items()) {
      if (!v.is_string()) {
        problems.push_back({s.file, where + ".overrides." + k, v.dump(), "the value as YAML text (a string)"});
        continue;
      }
      if (!(k.rfind("robot.", 0) == 0 || k.rfind("truth.", 0) == 0 || k.rfind("subjects.", 0) == 0)) {
        problems.push_back({s.file, where + ".overrides." + k, v.get<std::string>(),
                            "a key of robot, truth or subjects (e.g. truth.mass_scale)"});
        continue;
      }
      robot.overrides.push_back({k, v.get<std::string>()});
    }
    s.robots.push_back(std::move(robot));
  }
  if (!problems.empty()) throw Error(std::move(problems));
  // Every value is checked by the loaders before a run starts: load the first robot's robot and truth now.
  for (const auto& robot : s.robots) {
    try {
      config::check_overrides(robot.overrides);
      config::load_robot(config::config_path("robot.yaml"), config::overrides_of(robot.overrides, "robot"));
      config::load_truth(config::config_path("truth.yaml"), config::overrides_of(robot.overrides, "truth"));
    } catch (const std::exception& e) {
      throw Error(s.file + ": a robot of the sample: " + e.what());
    }
  }
  return s;
}

UncertaintyResult run_uncertainty(const ReproduceOptions& options, const CalibrationSample& sample,
                                  const runtime::ControllerMaker& maker, const ReproduceProgress& progress) {
  const auto t0 = std::chrono::steady_clock::now();
  ReproduceOptions base = options;  // the same experiments, controllers and subjects
  base.write_logs = false;
  base.figures = false;
  base.sweep_frequencies_hz.clear();
  base.uncertainty_dir.clear();
  base.jobs = 1;
  base.out_dir = ".";
  const auto seeds = static_cast<std::size_t>(options.uncertainty_seeds);
  const std::size_t n = sample.robots.size() * seeds;

  // Per robot x seed: each controller's Table-7 figures and sine figures.
  static const char* const kKeys[] = {"me_pct", "ae_pct", "rmsd_deg", "mean_me_pct", "mean_ae_pct", "mean_rmsd_deg"};
  struct One {
    std::vector<std::vector<std::pair<std::string, double>>> table7;  // per controller
    std::vector<std::vector<FigureCompare>> figures;                  // per controller
    std::size_t runs = 0, stopped = 0;
  };
  std::vector<One> all(n);
  std::mutex m;
  std::size_t done = 0;
  parallel_for(n, options.jobs, [&](std::size_t k) {
    const auto& robot = sample.robots[k / seeds];
    ReproduceOptions ro = base;
    ro.model_overrides = robot.overrides;
    ro.overrides.seed = robot.seed + (k % seeds) * kSeedStride;
    const ReproduceResult res = run_experiments(ro, maker);
    One& one = all[k];
    one.runs = res.runs.size();
    for (const auto& run : res.runs) one.stopped += !run.completed;
    for (const auto& c : options.controllers) {
      const Table7Row t = table7_row(res, c);
      std::vector<std::pair<std::string, double>> row;
      for (const auto& [part, has, pm] : {std::tuple{"no_subject", t.has_no_subject, t.no_subject},
                                          std::tuple{"with_subject", t.has_subject, t.with_subject}}) {
        if (!has) continue;
        const double v[] = {pm.me_pct, pm.ae_pct, pm.rmsd_deg, pm.mean_me_pct, pm.mean_ae_pct, pm.mean_rmsd_deg};
        for (std::size_t q = 0; q < 6; ++q) row.emplace_back(std::string(part) + "." + kKeys[q], v[q]);
      }
      one.table7.push_back(std::move(row));
      one.figures.push_back(compare_to_paper(res, c));
    }
    if (progress) {
      std::lock_guard<std::mutex> lock(m);
      progress(++done, n, fmt::format("uncertainty: robot {} seed {}", k / seeds + 1, ro.overrides.seed.value_or(0)));
    }
  });

  UncertaintyResult u;
  u.sample_file = sample.file;
  u.sets = sample.robots.size();
  u.seeds = seeds;
  for (const auto& one : all) {
    u.runs += one.runs;
    u.stopped_runs += one.stopped;
  }
  for (std::size_t c = 0; c < options.controllers.size(); ++c) {
    UncertaintyResult::Controller uc;
    uc.controller = options.controllers[c];
    const auto& first = all.front();
    for (std::size_t q = 0; q < first.table7[c].size(); ++q) {
      std::vector<double> v;
      for (const auto& one : all) v.push_back(one.table7[c][q].second);
      uc.table7.emplace_back(first.table7[c][q].first, interval_of(v));
      uc.table7_values.emplace_back(first.table7[c][q].first, std::move(v));
    }
    for (std::size_t f = 0; f < first.figures[c].size(); ++f) {
      std::vector<double> v;
      for (const auto& one : all) v.push_back(one.figures[c][f].ours);
      uc.figures.push_back({first.figures[c][f].name, first.figures[c][f].paper, interval_of(v),
                            first.figures[c][f].upper_bound});
    }
    u.controllers.push_back(std::move(uc));
  }
  u.wall_s = seconds_since(t0);
  return u;
}

}  // namespace softankle::experiment

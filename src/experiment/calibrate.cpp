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
#include "journal.hpp"
#include "uncertainty.hpp"

namespace softankle::experiment {

namespace fs = std::filesystem;
using detail::JournalKind;
using detail::JournalLines;
using detail::JournalWriter;
using detail::journal_file;
using detail::open_journals;
using detail::remove_journals;
using detail::submit_parts;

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

const JournalKind kRobotsJournal{"calibration", "robots", "calibration", "robot"};
// What a calibration writes in its DIR (--overwrite removes them, and nothing else).
const std::vector<std::string> kCalibrationFiles{"report.md",    "calibration.json", "sample.json",
                                                 "robots.jsonl*", "shards",           "slurm"};

// What decides the robots a calibration draws and what each one gives: a progress file is resumed only by a
// calibration with the same (the accepted fraction is not among them: it only selects).
nlohmann::json progress_fingerprint(const CalibrationResult& r, const ReproduceOptions& base) {
  const auto& o = r.options;
  nlohmann::json ov = nlohmann::json::object();
  if (base.overrides.periods) ov["periods"] = *base.overrides.periods;
  if (base.overrides.frequency_hz) ov["frequency_hz"] = *base.overrides.frequency_hz;
  if (base.overrides.seed) ov["seed"] = *base.overrides.seed;
  return {{"target", o.target}, {"sets", o.sets}, {"seed", o.seed}, {"parameters", parameters_json(r.parameters)},
          {"scenarios", o.scenario_dir.empty() ? "" : fs::absolute(o.scenario_dir).lexically_normal().string()},
          {"overrides", ov}};
}

nlohmann::json figures_json(const std::vector<FigureCompare>& figures) {
  nlohmann::json figs = nlohmann::json::array();
  for (const auto& f : figures) {
    figs.push_back({{"name", f.name}, {"group", static_cast<int>(f.group)}, {"paper", f.paper}, {"ours", f.ours},
                    {"upper_bound", f.upper_bound}, {"percent_change", f.percent_change}, {"error", f.error}});
  }
  return figs;
}

nlohmann::json set_line(const CalibrationSet& s) {
  return {{"seed", s.seed}, {"values", s.values}, {"completed", s.completed},
          {"stopped_by", s.stopped_by}, {"figures", figures_json(s.figures)}};
}

// A NaN figure is written as null by nlohmann::json: read back as NaN.
double number_or_nan(const nlohmann::json& j) {
  return j.is_number() ? j.get<double>() : std::numeric_limits<double>::quiet_NaN();
}

std::vector<FigureCompare> figures_of_json(const nlohmann::json& figs) {
  std::vector<FigureCompare> out;
  for (const auto& f : figs) {
    FigureCompare c;
    c.name = f.at("name").get<std::string>();
    c.group = static_cast<FigureGroup>(f.at("group").get<int>());
    c.paper = number_or_nan(f.at("paper"));
    c.ours = number_or_nan(f.at("ours"));
    c.upper_bound = f.at("upper_bound").get<bool>();
    c.percent_change = f.at("percent_change").get<bool>();
    c.error = number_or_nan(f.at("error"));
    out.push_back(std::move(c));
  }
  return out;
}

CalibrationSet set_of_line(const nlohmann::json& j) {
  CalibrationSet s;
  s.seed = j.at("seed").get<std::uint64_t>();
  s.values = j.at("values").get<std::vector<double>>();
  s.completed = j.at("completed").get<bool>();
  s.stopped_by = j.at("stopped_by").get<std::string>();
  s.figures = figures_of_json(j.at("figures"));
  s.discrepancy = discrepancy(s.figures);
  return s;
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
  const nlohmann::json fingerprint = progress_fingerprint(r, base);
  const JournalLines lines =
      open_journals(o.out_dir, kRobotsJournal, fingerprint, o.sets + 1, o.part, o.parts, "calibration.json",
                    kCalibrationFiles, o.overwrite,
                    [](const nlohmann::json& j) { (void)set_of_line(j); });
  std::vector<std::optional<CalibrationSet>> finished(o.sets + 1);
  for (std::size_t k = 0; k < lines.size(); ++k) {
    if (lines[k]) finished[k] = set_of_line(*lines[k]);
  }
  JournalWriter journal(journal_file(o.out_dir, kRobotsJournal, o.part, o.parts));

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
    journal.add(k, set_line(s));
    (k == 0 ? r.shipped : r.sets[k - 1]) = std::move(s);
    if (progress) progress(++done, o.sets + 1, k == 0 ? "the shipped robot" : fmt::format("robot {}", k));
  });
  journal.check();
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
  remove_journals(o.out_dir, kRobotsJournal);  // every robot is in calibration.json now
  return r;
}

std::string calibration_shard_file(const std::string& dir, std::size_t part) {
  return detail::shard_file(dir, kRobotsJournal, part);
}

SlurmPartsSubmission submit_calibration_slurm(const CalibrationOptions& options, const SlurmParts& slurm) {
  validate(options);
  std::vector<Problem> problems;
  if (options.parts > 0) problems.push_back({"", "--part", fmt::format("{}/{}", options.part, options.parts), "no --part with --slurm"});
  if (auto p = tasks_per_array_task_problem(slurm.per_job, "--robots-per-job")) problems.push_back(std::move(*p));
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
  const std::string dir = fs::absolute(options.out_dir).lexically_normal().string();
  // DIR as a calibration prepares it; its journal then says that the shards to come are this calibration's.
  (void)open_journals(dir, kRobotsJournal, progress_fingerprint(r, base), options.sets + 1, 0, 0, "calibration.json",
                      kCalibrationFiles, options.overwrite, {});
  std::string args = fmt::format("calibrate --target {} --sets {} --seed {}", shell_quote(options.target), options.sets,
                                 options.seed);
  if (options.overrides.periods) args += fmt::format(" --periods {}", *options.overrides.periods);
  if (!options.scenario_dir.empty()) args += " --scenarios " + shell_quote(fs::absolute(options.scenario_dir).string());
  if (!options.ranges_file.empty()) args += " --ranges " + shell_quote(fs::absolute(options.ranges_file).string());
  const std::size_t robots = options.sets + 1;
  return submit_parts(dir, "calibrate",
                      fmt::format("softankle calibrate: {} robots, about {} per array task (docs/calibration.md)",
                                  robots, slurm.per_job),
                      args, robots, slurm);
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

namespace {

// Per task (a robot x seed): each controller's Table-7 figures and its published figures.
struct UncertaintyTask {
  std::vector<std::vector<std::pair<std::string, double>>> table7;  // per controller
  std::vector<std::vector<FigureCompare>> figures;                  // per controller
  std::size_t runs = 0, stopped = 0;
};

nlohmann::json task_line(const UncertaintyTask& t) {
  nlohmann::json cs = nlohmann::json::array();
  for (std::size_t c = 0; c < t.table7.size(); ++c) {
    nlohmann::json t7 = nlohmann::json::array();
    for (const auto& [key, v] : t.table7[c]) t7.push_back({key, v});
    cs.push_back({{"table7", t7}, {"figures", figures_json(t.figures[c])}});
  }
  return {{"runs", t.runs}, {"stopped", t.stopped}, {"controllers", cs}};
}

UncertaintyTask task_of_line(const nlohmann::json& j, std::size_t controllers) {
  UncertaintyTask t;
  t.runs = j.at("runs").get<std::size_t>();
  t.stopped = j.at("stopped").get<std::size_t>();
  const auto& cs = j.at("controllers");
  if (cs.size() != controllers) throw std::runtime_error("its controllers are not the reproduction's");
  for (const auto& c : cs) {
    std::vector<std::pair<std::string, double>> row;
    for (const auto& kv : c.at("table7")) row.emplace_back(kv.at(0).get<std::string>(), number_or_nan(kv.at(1)));
    t.table7.push_back(std::move(row));
    t.figures.push_back(figures_of_json(c.at("figures")));
  }
  return t;
}

// What decides the tasks of a reproduction over a sample and what each gives: the sample's robots (not its path),
// the seeds, the experiments as run. Not the main reproduction's own seed, its figures, logs or threads.
nlohmann::json uncertainty_fingerprint(const ReproduceOptions& o, const CalibrationSample& sample) {
  nlohmann::json robots = nlohmann::json::array();
  for (const auto& r : sample.robots) {
    nlohmann::json ov = nlohmann::json::array();
    for (const auto& m : r.overrides) ov.push_back({m.key, m.value});
    robots.push_back({{"seed", r.seed}, {"overrides", ov}});
  }
  nlohmann::json model = nlohmann::json::array();
  for (const auto& m : o.model_overrides) model.push_back({m.key, m.value});
  nlohmann::json experiments = nlohmann::json::array();
  for (auto e : o.experiments) experiments.push_back(to_string(e));
  nlohmann::json ov = nlohmann::json::object();
  if (o.overrides.periods) ov["periods"] = *o.overrides.periods;
  if (o.overrides.frequency_hz) ov["frequency_hz"] = *o.overrides.frequency_hz;
  return {{"robots", robots},
          {"seeds", o.uncertainty_seeds},
          {"controllers", o.controllers},
          {"subjects", o.subjects},
          {"experiments", experiments},
          {"scenarios", o.scenario_dir.empty() ? "" : fs::absolute(o.scenario_dir).lexically_normal().string()},
          {"overrides", ov},
          {"model_overrides", model}};
}

std::size_t uncertainty_tasks(const ReproduceOptions& o, const CalibrationSample& sample) {
  return sample.robots.size() * static_cast<std::size_t>(o.uncertainty_seeds);
}

}  // namespace

namespace detail {

const JournalKind kUncertaintyJournal{"uncertainty", "uncertainty", "uncertainty reproduction", "task"};
const std::vector<std::string> kReproduceFiles{"report.md",          "summary.json", "logs", "figures",
                                               "uncertainty.jsonl*", "shards",       "slurm"};

JournalLines open_uncertainty(const ReproduceOptions& o, const CalibrationSample& sample) {
  const std::size_t controllers = o.controllers.size();
  return open_journals(o.out_dir, kUncertaintyJournal, uncertainty_fingerprint(o, sample), uncertainty_tasks(o, sample),
                       o.uncertainty_part, o.uncertainty_parts, "summary.json", kReproduceFiles, o.overwrite,
                       [controllers](const nlohmann::json& j) { (void)task_of_line(j, controllers); });
}

UncertaintyResult run_uncertainty(const ReproduceOptions& options, const CalibrationSample& sample,
                                  const JournalLines& finished, const runtime::ControllerMaker& maker,
                                  const ReproduceProgress& progress) {
  const auto t0 = std::chrono::steady_clock::now();
  ReproduceOptions base = options;  // the same experiments, controllers and subjects
  base.write_logs = false;
  base.figures = false;
  base.sweep_frequencies_hz.clear();
  base.uncertainty_dir.clear();
  base.uncertainty_parts = 0;
  base.jobs = 1;
  base.out_dir = ".";
  const auto seeds = static_cast<std::size_t>(options.uncertainty_seeds);
  const std::size_t n = uncertainty_tasks(options, sample);
  const std::size_t part = options.uncertainty_part, parts = options.uncertainty_parts;
  if (finished.size() != n) throw Error(fmt::format("uncertainty: {} journal entries for {} tasks", finished.size(), n));

  static const char* const kKeys[] = {"me_pct", "ae_pct", "rmsd_deg", "mean_me_pct", "mean_ae_pct", "mean_rmsd_deg"};
  std::vector<std::optional<UncertaintyTask>> all(n);
  std::vector<std::size_t> pending;
  UncertaintyResult u;
  for (std::size_t k = 0; k < n; ++k) {
    if (finished[k]) {
      all[k] = task_of_line(*finished[k], options.controllers.size());
      ++u.resumed;
    } else if (parts == 0 || k % parts == part) {
      pending.push_back(k);
    }
  }
  u.ran = pending.size();
  // Each task's line is appended as it ends: a killed reproduction loses only the tasks it was running.
  detail::JournalWriter journal(journal_file(options.out_dir, kUncertaintyJournal, part, parts));
  std::mutex m;
  std::size_t done = u.resumed;
  const std::size_t total = parts == 0 ? n : u.resumed + pending.size();
  parallel_for(pending.size(), options.jobs, [&](std::size_t j) {
    const std::size_t k = pending[j];
    const auto& robot = sample.robots[k / seeds];
    ReproduceOptions ro = base;
    ro.model_overrides = robot.overrides;
    ro.overrides.seed = robot.seed + (k % seeds) * kSeedStride;
    const ReproduceResult res = run_experiments(ro, maker);
    UncertaintyTask one;
    one.runs = res.runs.size();
    for (const auto& run : res.runs) one.stopped += !run.completed;
    for (const auto& c : options.controllers) {
      const Table7Row t = table7_row(res, c);
      std::vector<std::pair<std::string, double>> row;
      for (const auto& [name, has, pm] : {std::tuple{"no_subject", t.has_no_subject, t.no_subject},
                                          std::tuple{"with_subject", t.has_subject, t.with_subject}}) {
        if (!has) continue;
        const double v[] = {pm.me_pct, pm.ae_pct, pm.rmsd_deg, pm.mean_me_pct, pm.mean_ae_pct, pm.mean_rmsd_deg};
        for (std::size_t q = 0; q < 6; ++q) row.emplace_back(std::string(name) + "." + kKeys[q], v[q]);
      }
      one.table7.push_back(std::move(row));
      one.figures.push_back(compare_to_paper(res, c));
    }
    std::lock_guard<std::mutex> lock(m);
    journal.add(k, task_line(one));
    all[k] = std::move(one);
    if (progress) {
      progress(++done, total, fmt::format("uncertainty: robot {} seed {}", k / seeds + 1, ro.overrides.seed.value_or(0)));
    }
  });
  journal.check();

  u.sample_file = sample.file;
  u.sets = sample.robots.size();
  u.seeds = seeds;
  for (const auto& one : all) {
    if (!one) continue;
    u.runs += one->runs;
    u.stopped_runs += one->stopped;
  }
  u.wall_s = seconds_since(t0);
  if (parts > 0) {
    u.part_only = true;
    return u;
  }
  for (std::size_t c = 0; c < options.controllers.size(); ++c) {
    UncertaintyResult::Controller uc;
    uc.controller = options.controllers[c];
    const auto& first = *all.front();
    for (std::size_t q = 0; q < first.table7[c].size(); ++q) {
      std::vector<double> v;
      for (const auto& one : all) v.push_back(one->table7[c][q].second);
      uc.table7.emplace_back(first.table7[c][q].first, interval_of(v));
      uc.table7_values.emplace_back(first.table7[c][q].first, std::move(v));
    }
    for (std::size_t f = 0; f < first.figures[c].size(); ++f) {
      std::vector<double> v;
      for (const auto& one : all) v.push_back(one->figures[c][f].ours);
      uc.figures.push_back({first.figures[c][f].name, first.figures[c][f].paper, interval_of(v),
                            first.figures[c][f].upper_bound});
    }
    u.controllers.push_back(std::move(uc));
  }
  u.wall_s = seconds_since(t0);
  return u;
}

}  // namespace detail

SlurmPartsSubmission submit_uncertainty_slurm(const ReproduceOptions& options, const SlurmParts& slurm) {
  validate(options);
  std::vector<Problem> problems;
  if (options.uncertainty_dir.empty()) {
    problems.push_back({"", "--slurm", "", "--uncertainty (the runs over the sample are what it submits)", 0,
                        "only with --uncertainty"});
  }
  if (options.uncertainty_parts > 0) {
    problems.push_back({"", "--part", fmt::format("{}/{}", options.uncertainty_part, options.uncertainty_parts),
                        "no --part with --slurm"});
  }
  if (auto p = tasks_per_array_task_problem(slurm.per_job, "--tasks-per-job")) problems.push_back(std::move(*p));
  if (!options.model_overrides.empty()) {
    problems.push_back({"", "model overrides", "", "none with --slurm (the array tasks' command line has none)"});
  }
  if (!problems.empty()) throw Error(std::move(problems));
  const CalibrationSample sample = load_calibration_sample(options.uncertainty_dir);
  load_experiment_scenarios(options.scenario_dir, options.subjects, options.overrides);  // bad scenarios fail here
  ReproduceOptions o = options;
  o.out_dir = fs::absolute(options.out_dir).lexically_normal().string();
  // DIR as reproduce prepares it; its journal then says that the shards to come are this reproduction's.
  (void)detail::open_uncertainty(o, sample);
  std::vector<std::string> subjects, experiments;
  for (int s : o.subjects) subjects.push_back(std::to_string(s));
  for (auto e : o.experiments) experiments.emplace_back(to_string(e));
  const auto join = [](const std::vector<std::string>& v) {
    std::string out;
    for (const auto& x : v) out += (out.empty() ? "" : ",") + x;
    return out;
  };
  std::string args = fmt::format("reproduce --uncertainty {} --uncertainty-seeds {} --controllers {} --subjects {} "
                                 "--experiments {} --no-figures --no-logs",
                                 shell_quote(fs::absolute(sample.file).string()), o.uncertainty_seeds,
                                 shell_quote(join(o.controllers)), subjects.empty() ? "none" : join(subjects),
                                 join(experiments));
  if (o.overrides.periods) args += fmt::format(" --periods {}", *o.overrides.periods);
  if (o.overrides.frequency_hz) args += fmt::format(" --frequency-hz {}", *o.overrides.frequency_hz);
  if (!o.scenario_dir.empty()) args += " --scenarios " + shell_quote(fs::absolute(o.scenario_dir).string());
  const std::size_t n = uncertainty_tasks(o, sample);
  return detail::submit_parts(o.out_dir, "uncertainty",
                              fmt::format("softankle reproduce --uncertainty: {} robots x {} seeds, about {} per array "
                                          "task (docs/calibration.md)",
                                          sample.robots.size(), o.uncertainty_seeds, slurm.per_job),
                              args, n, slurm);
}

}  // namespace softankle::experiment

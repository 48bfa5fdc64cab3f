#include "softankle/experiment/reproduce.hpp"
#include "softankle/experiment/study.hpp"

#include <algorithm>
#include <atomic>
#include <cctype>
#include <chrono>
#include <cmath>
#include <exception>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <set>
#include <sstream>
#include <stdexcept>
#include <thread>

#include <fmt/format.h>

#include "softankle/control/trajectory.hpp"
#include "softankle/config/loader.hpp"
#include "softankle/core/error.hpp"
#include "softankle/experiment/output.hpp"
#include "softankle/runtime/scenario_run.hpp"
#include "softankle/experiment/figures.hpp"
#include "softankle/experiment/calibrate.hpp"
#include "softankle/experiment/report.hpp"
#include "softankle/model/kinematics.hpp"
#include "uncertainty.hpp"

#ifndef SOFTANKLE_VERSION
#define SOFTANKLE_VERSION "unknown"
#endif

namespace softankle::experiment {

namespace fs = std::filesystem;

namespace {

double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

std::string number_text(double v) { return fmt::format("{}", v); }

void require(bool ok, const std::string& field, double value, const std::string& accepted) {
  if (!ok) throw Error(Problem{"", field, number_text(value), accepted});
}


// Evaluated window of a run of experiment e.
std::pair<double, double> evaluated_window(Experiment e, const Protocol& p) {
  switch (e) {
    case Experiment::kStep: return {p.step_time_s, step_duration_s(p)};
    case Experiment::kDisturbance: return {p.approach_s, disturbance_duration_s(p)};
    default: return {p.approach_s, sine_duration_s(p)};
  }
}

// A signal of the rows in [from_s, to_s) (the rows are those before the protective stop).
std::vector<double> column(std::span<const runtime::LogRecord> rows, double from_s, double to_s,
                           const std::function<double(const runtime::LogRecord&)>& f) {
  std::vector<double> v;
  for (const auto& r : rows) {
    if (r.t_s >= from_s && r.t_s < to_s) v.push_back(f(r));
  }
  return v;
}

double largest_actuator_error_mm(const runtime::LogRecord& r) {
  double e = 0.0;
  for (std::size_t i = 0; i < 3; ++i) e = std::max(e, std::abs(r.x[i] - r.x_d[i]));
  return e * 1e3;
}

Series keep_series(std::span<const runtime::LogRecord> rows, int decimation, double period_s,
                   std::pair<double, double> zoom) {
  Series s;
  const auto d = static_cast<std::size_t>(std::max(1, decimation));
  s.dt_s = period_s * static_cast<double>(d);
  const std::size_t n = (rows.size() + d - 1) / d;
  auto reserve = [n](std::vector<double>& v) { v.reserve(n); };
  reserve(s.t_s);
  reserve(s.external_force_n);
  for (std::size_t i = 0; i < 3; ++i) {
    reserve(s.x_desired_mm[i]);
    reserve(s.x_mm[i]);
    reserve(s.pressure_cmd_bar[i]);
    reserve(s.voltage_v[i]);
  }
  for (std::size_t j = 0; j < 2; ++j) {
    reserve(s.q_desired_deg[j]);
    reserve(s.q_deg[j]);
    reserve(s.tau_d_hat_nm[j]);
    reserve(s.human_torque_nm[j]);
    reserve(s.external_torque_nm[j]);
  }
  for (std::size_t k = 0; k < rows.size(); k += d) {
    const auto& r = rows[k];
    s.t_s.push_back(r.t_s);
    s.external_force_n.push_back(r.f_ext);
    for (std::size_t u = 0; u < 3; ++u) {
      s.x_desired_mm[u].push_back(r.x_d[u] * 1e3);
      s.x_mm[u].push_back(r.x[u] * 1e3);
      s.pressure_cmd_bar[u].push_back(pa2bar(r.p_cmd[u]));
      s.voltage_v[u].push_back(r.u_ctrl[u]);
    }
    for (std::size_t u = 0; u < 2; ++u) {
      s.q_desired_deg[u].push_back(rad2deg(r.q_d[u]));
      s.q_deg[u].push_back(rad2deg(r.q[u]));
      s.tau_d_hat_nm[u].push_back(r.tau_d_hat[u]);
      s.human_torque_nm[u].push_back(r.tau_human[u]);
      s.external_torque_nm[u].push_back(r.tau_ext[u]);
    }
  }
  for (const auto& r : rows) {
    if (!(r.t_s >= zoom.first && r.t_s < zoom.second)) continue;
    s.zoom_t_s.push_back(r.t_s);
    for (std::size_t i = 0; i < 3; ++i) s.zoom_pressure_cmd_bar[i].push_back(pa2bar(r.p_cmd[i]));
  }
  return s;
}

StepResult step_result(std::span<const runtime::LogRecord> rows, const Protocol& p) {
  StepResult s;
  if (rows.empty()) return s;
  const double ts = p.step_time_s;
  // Desired values before and after the step: the first row and the last one.
  const runtime::LogRecord& first = rows.front();
  const runtime::LogRecord& last = rows.back();
  double largest_mm = 0.0;
  for (std::size_t i = 0; i < 3; ++i) largest_mm = std::max(largest_mm, std::abs(last.x_d[i] - first.x_d[i]) * 1e3);
  const std::vector<double> t = column(rows, -1.0, 1e9, [](const runtime::LogRecord& r) { return r.t_s; });
  StepOptions act;
  act.band_fraction = p.step_band_fraction;
  act.band_reference = largest_mm;
  for (std::size_t i = 0; i < 3; ++i) {
    const std::vector<double> y = column(rows, -1.0, 1e9, [i](const runtime::LogRecord& r) { return r.x[i] * 1e3; });
    s.actuator[i] = step_metrics(t, y, ts, first.x_d[i] * 1e3, last.x_d[i] * 1e3, act);
  }
  s.band_mm = act.band_fraction * largest_mm;
  StepOptions ang;
  ang.band_fraction = p.step_band_fraction;
  for (std::size_t j = 0; j < 2; ++j) {
    const std::vector<double> y = column(rows, -1.0, 1e9, [j](const runtime::LogRecord& r) { return rad2deg(r.q[j]); });
    s.angle[j] = step_metrics(t, y, ts, rad2deg(first.q_d[j]), rad2deg(last.q_d[j]), ang);
  }
  return s;
}

std::vector<PhaseResult> phase_results(std::span<const runtime::LogRecord> rows, const Protocol& p) {
  std::vector<PhaseResult> out;
  const std::vector<double> onsets = phase_onsets_s(p);
  const double period = 1.0 / p.frequency_hz;
  const double end_run = disturbance_duration_s(p);
  const std::vector<double> t = column(rows, -1.0, 1e9, [](const runtime::LogRecord& r) { return r.t_s; });
  const std::vector<double> e = column(rows, -1.0, 1e9, largest_actuator_error_mm);
  // The undisturbed error: the largest error of the first phase without a force.
  double band = p.recovery_band_mm;
  for (std::size_t k = 0; k < p.phases.size(); ++k) {
    if (p.phases[k].force_n > 0.0 && p.phases[k].duration_s > 0.0) continue;
    const double end = std::min(onsets[k] + period, end_run);
    band = std::max(band, phase_metrics(t, e, onsets[k], end, p.recovery_band_mm).max_error);
    break;
  }
  for (std::size_t k = 0; k < p.phases.size(); ++k) {
    PhaseResult ph;
    ph.phase = p.phases[k];
    ph.onset_s = onsets[k];
    ph.end_s = std::min(onsets[k] + period, end_run);
    ph.band_mm = band;
    ph.metrics = phase_metrics(t, e, ph.onset_s, ph.end_s, band);
    out.push_back(ph);
  }
  return out;
}

struct RunJob {
  Experiment experiment;
  std::string controller;
  int subject;
};

std::string run_name(Experiment e, int subject) {
  if (e == Experiment::kSineSubject) return "sine-subject-" + std::to_string(subject);
  return to_string(e);
}

RunRecord execute(const RunJob& job, const ReproduceOptions& o, const ExperimentScenarios& scenarios,
                  const Protocol& p, const runtime::ControllerMaker& maker, double* control_period_s) {
  const auto t0 = std::chrono::steady_clock::now();
  const sim::Scenario& sc = scenarios.of(job.experiment, job.subject);
  SimulateRequest req;
  req.controller = job.controller;
  req.overrides = o.model_overrides;
  const SimulateOutcome out = simulate(sc, req, maker);
  const std::span<const runtime::LogRecord> rows = out.active_rows();
  *control_period_s = out.setup.truth.integrator.control_period_s;

  RunRecord rec;
  rec.experiment = job.experiment;
  rec.controller = job.controller;
  rec.subject = job.subject;
  rec.name = sc.name;
  rec.completed = out.completed();
  rec.supervisor = out.supervisor;
  rec.plant_nonfinite = out.plant_nonfinite;
  const auto [from_s, to_s] = evaluated_window(job.experiment, p);
  rec.tracking = tracking_metrics(rows, from_s, to_s);
  rec.desired_range_deg = rec.tracking.desired_range_deg;  // over the same rows and window
  const double chat_from = job.experiment == Experiment::kStep ? std::max(from_s, to_s - 5.0) : from_s;
  rec.chattering = chattering_index(rows, chat_from, to_s, p.chattering_cutoff_hz);
  if (job.experiment == Experiment::kStep) rec.step = step_result(rows, p);
  if (job.experiment == Experiment::kDisturbance) rec.phases = phase_results(rows, p);
  if (job.subject > 0) {
    for (std::size_t j = 0; j < 2; ++j) {
      const auto est = column(rows, from_s, to_s, [j](const runtime::LogRecord& r) { return r.tau_d_hat[j]; });
      const auto hum = column(rows, from_s, to_s, [j](const runtime::LogRecord& r) { return r.tau_human[j]; });
      rec.observer_correlation[j] = correlation(est, hum);
      rec.observer_gain[j] = regression_gain(hum, est);
    }
  }
  for (const auto& r : rows) {
    rec.force_saturated += (r.ctrl_flags & control::kFlagForceSaturated) != 0;
    rec.pressure_saturated += (r.ctrl_flags & control::kFlagPressureSaturated) != 0;
    rec.observer_bound += (r.ctrl_flags & control::kFlagObserverBound) != 0;
  }
  if (o.write_logs) {
    rec.log_path = "logs/" + rec.name + "-" + rec.controller + ".csv";
    const std::string full = (fs::path(o.out_dir) / rec.log_path).string();
    std::string why;
    if (!runtime::write_records_csv(full, out.rows, &why)) throw Error(why);
  }
  const bool sine = job.experiment == Experiment::kSineNoSubject || job.experiment == Experiment::kSineSubject;
  rec.series = keep_series(rows, o.decimation, *control_period_s,
                           sine ? zoom_window_s(p) : std::pair<double, double>{0.0, 0.0});
  rec.wall_s = seconds_since(t0);
  return rec;
}

std::vector<RunJob> plan_runs(const ReproduceOptions& o) {
  std::vector<RunJob> jobs;
  for (Experiment e : o.experiments) {
    if (e == Experiment::kSineSubject) {
      for (int s : o.subjects) {
        for (const auto& c : o.controllers) jobs.push_back({e, c, s});
      }
    } else {
      for (const auto& c : o.controllers) jobs.push_back({e, c, 0});
    }
  }
  return jobs;
}

double job_duration(const RunJob& j, const Protocol& p) {
  switch (j.experiment) {
    case Experiment::kStep: return step_duration_s(p);
    case Experiment::kDisturbance: return disturbance_duration_s(p);
    default: return sine_duration_s(p);
  }
}


/// One point of the sweep: a study task (study.hpp) of the sine's file at frequency f, its number of periods kept
/// (the duration approach + periods / f), with the sine's seed.
SweepPoint sweep_point(const std::string& controller, double f, const sim::Scenario& sine,
                       const runtime::ControllerMaker& maker) {
  SweepPoint pt;
  pt.controller = controller;
  pt.frequency_hz = f;
  const double f0 = sine.trajectory ? sine.trajectory->frequency_hz() : 0.0;
  if (!(f0 > 0.0)) {
    pt.error = "the sweep's scenario has no periodic trajectory";
    return pt;
  }
  const double approach = sine.trajectory->approach_s;
  const long cycles = std::lround((sine.duration_s - approach) * f0);
  StudyTask task;
  task.scenario = sine.file;
  task.controller = controller;
  task.seed = sine.seed;
  task.overrides = {{"scenario.trajectory.frequency_hz", number_text(f)},
                    {"scenario.duration_s", number_text(approach + static_cast<double>(cycles) / f)}};
  const StudyTaskResult r = run_study_task(task, &maker);
  if (r.status == "failed") {
    pt.error = r.error;
    return pt;
  }
  pt.tracking = r.tracking;
  pt.percent = percent_metrics(std::span<const TrackingMetrics>(&pt.tracking, 1),
                               std::span<const std::array<double, 2>>(&pt.tracking.desired_range_deg, 1));
  pt.amplitude_ratio = r.tracking.amplitude_ratio;
  pt.phase_lag_deg = r.tracking.phase_lag_deg;
  pt.ok = r.completed;
  if (!pt.ok) pt.error = "the supervisor stopped the run: " + r.supervisor_text;
  return pt;
}

}  // namespace

const char* to_string(Experiment e) noexcept {
  switch (e) {
    case Experiment::kStep: return "step";
    case Experiment::kSineNoSubject: return "sine-no-subject";
    case Experiment::kSineSubject: return "sine-subject";
    case Experiment::kDisturbance: return "disturbance";
  }
  return "?";
}

std::string display_name(const std::string& controller) {
  std::string s = controller;
  for (char& c : s) c = static_cast<char>(std::toupper(static_cast<unsigned char>(c)));
  return s;
}

double step_duration_s(const Protocol& p) { return p.step_time_s + p.step_after_s; }
double sine_duration_s(const Protocol& p) { return p.approach_s + static_cast<double>(p.periods) / p.frequency_hz; }
double disturbance_duration_s(const Protocol& p) {
  return p.approach_s + static_cast<double>(p.phases.size()) / p.frequency_hz;
}

std::vector<double> phase_onsets_s(const Protocol& p) {
  std::vector<double> t;
  for (std::size_t k = 0; k < p.phases.size(); ++k) {
    t.push_back(p.approach_s + (static_cast<double>(k) + p.onset_phase_deg / 360.0) / p.frequency_hz);
  }
  return t;
}

std::pair<double, double> zoom_window_s(const Protocol& p) {
  const double from = p.approach_s + 0.5 / p.frequency_hz;
  return {from, std::min(from + 2.0, sine_duration_s(p))};
}

// ---- the experiments' scenario files ----------------------------------------------------------------------------

std::string default_scenario_dir() {
  if (const char* env = std::getenv("SOFTANKLE_SCENARIO_DIR"); env != nullptr && *env != '\0') return env;
  return (fs::path(config::default_config_dir()).parent_path() / "scenarios").string();
}

const sim::Scenario& ExperimentScenarios::of(Experiment e, int subject) const {
  switch (e) {
    case Experiment::kStep: return step;
    case Experiment::kSineNoSubject: return sine_no_subject;
    case Experiment::kDisturbance: return disturbance;
    case Experiment::kSineSubject: break;
  }
  if (!(1 <= subject && subject <= 5) || !sine_subject[static_cast<std::size_t>(subject - 1)]) {
    throw Error(Problem{"", "subject", std::to_string(subject), "one of the subjects loaded (1 .. 5)"});
  }
  return *sine_subject[static_cast<std::size_t>(subject - 1)];
}

void apply_overrides(const ProtocolOverrides& o, sim::Scenario* sc) {
  if (o.seed) sc->seed = *o.seed;
  if (!sc->trajectory || !(o.frequency_hz || o.periods)) return;
  const double f0 = sc->trajectory->frequency_hz();
  if (!(f0 > 0.0)) return;  // not periodic (the step): nothing to change
  const double approach = sc->trajectory->approach_s;
  long cycles = std::lround((sc->duration_s - approach) * f0);
  if (sc->cycle_resistance) {
    cycles = static_cast<long>(sc->cycle_resistance->phases.size());
  } else if (o.periods) {
    cycles = *o.periods;
  }
  const double f = o.frequency_hz ? *o.frequency_hz : f0;
  sc->trajectory->set_frequency_hz(f);
  sc->duration_s = approach + static_cast<double>(cycles) / f;
}

namespace {
// What an experiment needs of its file; a Problem naming the key otherwise.
void require_kind(const sim::Scenario& sc, control::TrajectoryKind kind, const char* experiment) {
  if (!sc.trajectory || sc.trajectory->kind() != kind) {
    throw Error(Problem{sc.file, "trajectory.kind", sc.trajectory ? control::to_string(sc.trajectory->kind()) : "",
                        std::string(control::to_string(kind)) + " (the " + experiment + " experiment)"});
  }
}

sim::Scenario load_one(const fs::path& dir, const std::string& name, const ProtocolOverrides& o) {
  sim::Scenario sc = config::load_scenario((dir / (name + ".yaml")).string());
  apply_overrides(o, &sc);
  return sc;
}

void check_overrides(const ProtocolOverrides& o) {
  if (o.seed && !(*o.seed <= 2147483647ull)) {
    throw Error(Problem{"", "--seed", std::to_string(*o.seed), "0 .. 2147483647"});
  }
  if (o.frequency_hz && !(0.0 < *o.frequency_hz && *o.frequency_hz <= 5.0)) {
    throw Error(Problem{"", "--frequency-hz", number_text(*o.frequency_hz), "a frequency in (0, 5] Hz"});
  }
  if (o.periods && !(1 <= *o.periods && *o.periods <= 100)) {
    throw Error(Problem{"", "--periods", std::to_string(*o.periods), "1 .. 100"});
  }
}
}  // namespace

ExperimentScenarios load_experiment_scenarios(const std::string& dir_in, const std::vector<int>& subjects,
                                              const ProtocolOverrides& o) {
  check_overrides(o);
  const fs::path dir = dir_in.empty() ? fs::path(default_scenario_dir()) : fs::path(dir_in);
  ExperimentScenarios s;
  s.step = load_one(dir, "step", o);
  require_kind(s.step, control::TrajectoryKind::kStep, "step");
  s.sine_no_subject = load_one(dir, "sine-no-subject", o);
  require_kind(s.sine_no_subject, control::TrajectoryKind::kSine, "sine");
  if (s.sine_no_subject.subject_id) {
    throw Error(Problem{s.sine_no_subject.file, "subject", "", "no subject (the sine without subject)"});
  }
  for (int id : subjects) {
    if (!(1 <= id && id <= 5)) throw Error(Problem{"", "subject", std::to_string(id), "1 .. 5"});
    sim::Scenario sc = load_one(dir, "sine-subject-" + std::to_string(id), o);
    require_kind(sc, control::TrajectoryKind::kSine, "sine with a subject");
    if (sc.subject_id != id) {
      throw Error(Problem{sc.file, "subject.id", sc.subject_id ? std::to_string(*sc.subject_id) : "",
                          std::to_string(id) + " (the file of subject " + std::to_string(id) + ")"});
    }
    s.sine_subject[static_cast<std::size_t>(id - 1)] = std::move(sc);
  }
  s.disturbance = load_one(dir, "disturbance", o);
  require_kind(s.disturbance, control::TrajectoryKind::kDisturbanceSine, "sudden-resistance");
  if (!s.disturbance.cycle_resistance) {
    throw Error(Problem{s.disturbance.file, "resistance_cycles", "", "the forces per cycle of the sudden-resistance test"});
  }
  // Everything checked before anything runs: each trajectory within its range of motion and limits, each force
  // window shorter than a cycle at the frequency asked for.
  const double period = 1.0 / s.disturbance.trajectory->frequency_hz();
  const auto& phases = s.disturbance.cycle_resistance->phases;
  for (std::size_t k = 0; k < phases.size(); ++k) {
    if (!(phases[k].duration_s < period)) {
      throw Error(Problem{s.disturbance.file, "resistance_cycles.phases[" + std::to_string(k) + "].duration_s",
                          number_text(phases[k].duration_s),
                          "shorter than one cycle of the sine (" + number_text(period) +
                              " s at this frequency; leave the disturbance test out at this frequency)"});
    }
  }
  const sim::Scenario* all[] = {&s.step, &s.sine_no_subject, &s.disturbance};
  for (const sim::Scenario* sc : all) {
    (void)control::make_trajectory(*sc->trajectory, sc->initial_pose_rad, sc->duration_s, model::RangeOfMotion{});
  }
  return s;
}

Protocol protocol_of(const ExperimentScenarios& s, const Protocol& analysis) {
  Protocol p = analysis;
  const sim::Scenario& sine = s.sine_no_subject;
  const control::TrajectorySpec& ts = *sine.trajectory;
  p.seed = sine.seed;
  p.frequency_hz = ts.frequency_hz();
  p.amplitude_deg = rad2deg(std::get<control::SineParams>(ts.params).amplitude_rad[0]);
  p.approach_s = ts.approach_s;
  p.periods = static_cast<int>(std::lround((sine.duration_s - ts.approach_s) * p.frequency_hz));
  const auto& step = std::get<control::StepParams>(s.step.trajectory->params);
  p.step_time_s = step.t_step_s;
  p.step_after_s = s.step.duration_s - step.t_step_s;
  p.step_target_deg = {rad2deg(step.q1_rad[0]), rad2deg(step.q1_rad[1])};
  const sim::CycleResistance& cr = *s.disturbance.cycle_resistance;
  p.phases.clear();
  for (const auto& ph : cr.phases) p.phases.push_back({ph.force_n, ph.duration_s});
  p.onset_phase_deg = cr.onset_phase_deg;
  p.toe_point_m = cr.point_m;
  return p;
}

std::vector<double> parse_frequency_list(const std::string& spec) {
  auto number = [&](const std::string& text) {
    std::size_t used = 0;
    double v = 0.0;
    try {
      v = std::stod(text, &used);
    } catch (const std::exception&) {
      used = 0;
    }
    if (used == 0 || used != text.size() || !(v > 0.0 && v <= 5.0)) {
      throw Error("frequency list '" + spec + "': '" + text +
                                  "' is not a frequency in (0, 5] Hz (give FROM:TO:COUNT or F1,F2,...)");
    }
    return v;
  };
  std::vector<double> out;
  if (spec.find(':') != std::string::npos) {
    std::vector<std::string> parts;
    std::stringstream ss(spec);
    std::string part;
    while (std::getline(ss, part, ':')) parts.push_back(part);
    if (parts.size() != 3) throw Error("frequency list '" + spec + "': expected FROM:TO:COUNT");
    const double a = number(parts[0]), b = number(parts[1]);
    std::size_t used = 0;
    long n = 0;
    try {
      n = std::stol(parts[2], &used);
    } catch (const std::exception&) {
      used = 0;
    }
    if (used == 0 || used != parts[2].size() || n < 2 || n > 100) {
      throw Error("frequency list '" + spec + "': COUNT '" + parts[2] + "' must be an integer 2 .. 100");
    }
    if (!(a < b)) throw Error("frequency list '" + spec + "': FROM must be below TO");
    for (long k = 0; k < n; ++k) out.push_back(a + (b - a) * static_cast<double>(k) / static_cast<double>(n - 1));
  } else {
    std::stringstream ss(spec);
    std::string part;
    while (std::getline(ss, part, ',')) out.push_back(number(part));
    if (out.empty() || out.size() > 100) throw Error("frequency list '" + spec + "': 1 .. 100 values");
    std::sort(out.begin(), out.end());
  }
  return out;
}

void validate(const ReproduceOptions& o) {
  check_overrides(o.overrides);
  config::check_overrides(o.model_overrides);
  for (const auto& m : o.model_overrides) {
    if (!(m.key.rfind("robot.", 0) == 0 || m.key.rfind("truth.", 0) == 0 || m.key.rfind("subjects.", 0) == 0)) {
      throw Error(Problem{"", m.key, m.value, "an override of robot, truth or subjects (the experiments' scenarios "
                                              "and controllers are their own)"});
    }
  }
  if (!(1 <= o.uncertainty_seeds && o.uncertainty_seeds <= 100)) {
    throw Error(Problem{"", "uncertainty_seeds", std::to_string(o.uncertainty_seeds), "1 .. 100"});
  }
  if (o.uncertainty_parts > 0 && o.uncertainty_dir.empty()) {
    throw Error(Problem{"", "--part", fmt::format("{}/{}", o.uncertainty_part, o.uncertainty_parts),
                        "only with --uncertainty (a part of the runs over the sample)"});
  }
  if (o.uncertainty_parts > 0 && o.uncertainty_part >= o.uncertainty_parts) {
    throw Error(Problem{"", "--part", fmt::format("{}/{}", o.uncertainty_part, o.uncertainty_parts), "I/C with I < C"});
  }
  const Protocol& a = o.analysis;
  require(a.chattering_cutoff_hz > 0.0, "chattering_cutoff_hz", a.chattering_cutoff_hz, "> 0 Hz");
  require(0.0 < a.step_band_fraction && a.step_band_fraction < 1.0, "step_band_fraction", a.step_band_fraction,
          "(0, 1)");
  require(a.recovery_band_mm > 0.0, "recovery_band_mm", a.recovery_band_mm, "> 0 mm");
  if (o.controllers.empty()) throw Error("controllers: give at least one controller");
  std::set<std::string> seen;
  for (const auto& c : o.controllers) {
    if (c.empty() || c.find_first_of(" /\\,") != std::string::npos) {
      throw Error("controller name '" + c + "': a name such as bs-smc or abs-smc");
    }
    if (!seen.insert(c).second) throw Error("controller '" + c + "' given twice");
  }
  std::set<int> subj;
  for (int s : o.subjects) {
    if (!(1 <= s && s <= 5)) throw Error("subject " + std::to_string(s) + ": accepted 1 .. 5");
    if (!subj.insert(s).second) throw Error("subject " + std::to_string(s) + " given twice");
  }
  if (o.experiments.empty()) throw Error("experiments: give at least one");
  const bool wants_subjects =
      std::find(o.experiments.begin(), o.experiments.end(), Experiment::kSineSubject) != o.experiments.end();
  if (wants_subjects && o.subjects.empty()) throw Error("subjects: give at least one subject (1 .. 5)");
  if (!(1 <= o.decimation && o.decimation <= 1000)) {
    throw Error("decimation = " + std::to_string(o.decimation) + ": accepted 1 .. 1000");
  }
  if (o.out_dir.empty()) throw Error("out: an output directory");
  for (double f : o.sweep_frequencies_hz) {
    require(0.0 < f && f <= 5.0, "sweep frequency", f, "(0, 5] Hz");
  }
  require(o.breakdown_me_pct > 0.0, "breakdown_me_pct", o.breakdown_me_pct, "> 0 %");
}

const RunRecord* ReproduceResult::find(Experiment e, const std::string& controller, int subject) const {
  for (const auto& r : runs) {
    if (r.experiment == e && r.controller == controller && r.subject == subject) return &r;
  }
  return nullptr;
}

void parallel_for(std::size_t n, unsigned jobs, const std::function<void(std::size_t)>& fn) {
  if (n == 0) return;
  unsigned threads = jobs != 0 ? jobs : std::max(1u, std::thread::hardware_concurrency());
  threads = static_cast<unsigned>(std::min<std::size_t>(threads, n));
  std::atomic<std::size_t> next{0};
  std::atomic<bool> failed{false};
  std::mutex m;
  std::size_t error_index = n;
  std::exception_ptr error;
  auto worker = [&]() {
    for (;;) {
      if (failed.load()) return;
      const std::size_t i = next.fetch_add(1);
      if (i >= n) return;
      try {
        fn(i);
      } catch (...) {
        std::lock_guard<std::mutex> lock(m);
        if (i < error_index) {
          error_index = i;
          error = std::current_exception();
        }
        failed.store(true);
      }
    }
  };
  if (threads <= 1) {
    worker();
  } else {
    std::vector<std::thread> pool;
    pool.reserve(threads);
    for (unsigned k = 0; k < threads; ++k) pool.emplace_back(worker);
    for (auto& t : pool) t.join();
  }
  if (error) std::rethrow_exception(error);
}

namespace {
SweepResult sweep(const ReproduceOptions& o, const ExperimentScenarios& scenarios,
                  const runtime::ControllerMaker& maker, const ReproduceProgress& progress) {
  SweepResult res;
  res.breakdown_me_pct = o.breakdown_me_pct;
  std::vector<double> freqs = o.sweep_frequencies_hz;
  std::sort(freqs.begin(), freqs.end());
  for (const auto& c : o.controllers) {
    for (double f : freqs) {
      SweepPoint pt;
      pt.controller = c;
      pt.frequency_hz = f;
      res.points.push_back(pt);
    }
  }
  // Longest runs (lowest frequencies) first for an even load.
  std::vector<std::size_t> order(res.points.size());
  for (std::size_t i = 0; i < order.size(); ++i) order[i] = i;
  std::stable_sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) {
    return res.points[a].frequency_hz < res.points[b].frequency_hz;
  });
  std::mutex m;
  std::size_t done = 0;
  parallel_for(order.size(), o.jobs, [&](std::size_t k) {
    SweepPoint& pt = res.points[order[k]];
    pt = sweep_point(pt.controller, pt.frequency_hz, scenarios.sine_no_subject, maker);
    if (progress) {
      std::lock_guard<std::mutex> lock(m);
      progress(++done, order.size(), "sweep " + number_text(pt.frequency_hz) + " Hz " + pt.controller);
    }
  });
  for (const auto& c : o.controllers) {
    double bd = 0.0;
    for (const auto& pt : res.points) {
      if (pt.controller != c) continue;
      const bool refused = !pt.ok && pt.error.find("the supervisor stopped") == std::string::npos;
      if (refused) continue;
      if (!pt.ok || pt.percent.me_pct > o.breakdown_me_pct) {
        bd = pt.frequency_hz;
        break;
      }
    }
    res.breakdown_hz.emplace_back(c, bd);
  }
  return res;
}
}  // namespace

SweepResult sweep_frequency(const ReproduceOptions& o, const runtime::ControllerMaker& maker,
                            const ReproduceProgress& progress) {
  validate(o);
  const ExperimentScenarios scenarios = load_experiment_scenarios(o.scenario_dir, {}, o.overrides);
  return sweep(o, scenarios, maker, progress);
}

namespace {

// The runs of one reproduction into res->runs: independent, each seeded from the protocol's seed and its own
// identity (the subject), so the result does not depend on which thread runs what. Longest first for an even load;
// stored in plan order.
void run_all(const ExperimentScenarios& scenarios, const runtime::ControllerMaker& maker,
             const ReproduceProgress& progress, ReproduceResult* out) {
  ReproduceResult& res = *out;
  const ReproduceOptions& o = res.options;
  const Protocol& protocol = res.protocol;
  const std::vector<RunJob> jobs = plan_runs(o);
  std::vector<std::size_t> order(jobs.size());
  for (std::size_t i = 0; i < order.size(); ++i) order[i] = i;
  std::stable_sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) {
    return job_duration(jobs[a], protocol) > job_duration(jobs[b], protocol);
  });
  res.runs.resize(jobs.size());
  std::vector<double> periods(jobs.size(), 0.0);
  std::mutex m;
  std::size_t done = 0;
  parallel_for(order.size(), o.jobs, [&](std::size_t k) {
    const std::size_t i = order[k];
    try {
      res.runs[i] = execute(jobs[i], o, scenarios, protocol, maker, &periods[i]);
    } catch (const std::exception& e) {
      throw Error(run_name(jobs[i].experiment, jobs[i].subject) + " with " + jobs[i].controller + ": " + e.what());
    }
    if (progress) {
      std::lock_guard<std::mutex> lock(m);
      progress(++done, jobs.size(), res.runs[i].name + " " + res.runs[i].controller);
    }
  });
  if (!periods.empty()) res.control_period_s = periods.front();
  for (const auto& r : res.runs) {
    if (!r.completed) {
      res.warnings.push_back(r.name + " with " + r.controller + ": the supervisor stopped the run at " +
                             fmt::format("{:.3f} s ({})", r.supervisor.t_s, r.supervisor.text) +
                             "; its figures are of the run up to there (marked †)");
    }
  }
}

}  // namespace

ReproduceResult run_experiments(const ReproduceOptions& options, const runtime::ControllerMaker& maker,
                                const ReproduceProgress& progress) {
  ReproduceOptions o = options;
  if (o.out_dir.empty() && !o.write_logs) o.out_dir = ".";  // nothing is written
  validate(o);
  const auto t0 = std::chrono::steady_clock::now();
  ReproduceResult res;
  res.options = o;
  res.version = SOFTANKLE_VERSION;
  const ExperimentScenarios scenarios = load_experiment_scenarios(o.scenario_dir, o.subjects, o.overrides);
  res.protocol = protocol_of(scenarios, o.analysis);
  run_all(scenarios, maker, progress, &res);
  res.runs_wall_s = seconds_since(t0);
  res.total_wall_s = res.runs_wall_s;
  return res;
}

ReproduceResult reproduce(const ReproduceOptions& options, const runtime::ControllerMaker& maker,
                          const ReproduceProgress& progress) {
  validate(options);
  const auto t0 = std::chrono::steady_clock::now();
  ReproduceResult res;
  res.options = options;
  res.version = SOFTANKLE_VERSION;
  const ReproduceOptions& o = res.options;
  // The experiments come from their scenario files, the flags' overrides applied.
  const ExperimentScenarios scenarios = load_experiment_scenarios(o.scenario_dir, o.subjects, o.overrides);
  res.protocol = protocol_of(scenarios, o.analysis);
  // The sample is read before anything is written or run, so that a bad calibration directory fails at once.
  std::optional<CalibrationSample> sample;
  detail::JournalLines finished;
  if (!o.uncertainty_dir.empty()) {
    sample = load_calibration_sample(o.uncertainty_dir);
    // DIR prepared, or the journals of an interrupted reproduction over the same sample taken (another's: an error).
    finished = detail::open_uncertainty(o, *sample);
    if (o.uncertainty_parts > 0) {  // an array task of --slurm: its share of the sample's runs, and nothing else
      res.uncertainty = detail::run_uncertainty(o, *sample, finished, maker, progress);
      res.total_wall_s = seconds_since(t0);
      return res;
    }
  } else {
    // Nothing old beside the new: a new or empty directory, or --overwrite (what reproduce writes is removed first).
    prepare_output_dir(o.out_dir, detail::kReproduceFiles, o.overwrite);
  }
  if (o.write_logs) {
    std::error_code ec;
    fs::create_directories(fs::path(o.out_dir) / "logs", ec);
    if (ec) throw Error(Problem{(fs::path(o.out_dir) / "logs").string(), "", "", "", 0, "cannot create: " + ec.message()});
  }
  run_all(scenarios, maker, progress, &res);
  res.runs_wall_s = seconds_since(t0);

  if (!o.sweep_frequencies_hz.empty()) res.sweep = sweep(o, scenarios, maker, progress);
  if (sample) res.uncertainty = detail::run_uncertainty(o, *sample, finished, maker, progress);

  const auto tf = std::chrono::steady_clock::now();
  if (o.figures) res.figure_files = write_figures(res, o.out_dir, o.jobs, &res.warnings);
  res.figures_wall_s = seconds_since(tf);

  res.summary_path = (fs::path(o.out_dir) / "summary.json").string();
  res.report_path = (fs::path(o.out_dir) / "report.md").string();
  res.total_wall_s = seconds_since(t0);
  const std::string summary = render_summary_json(res);
  write_file(res.summary_path, summary);
  if (!o.json_path.empty()) write_file(o.json_path, summary);
  write_file(res.report_path, render_report(res));
  if (sample) detail::remove_journals(o.out_dir, detail::kUncertaintyJournal);  // every task is in summary.json now
  return res;
}

}  // namespace softankle::experiment

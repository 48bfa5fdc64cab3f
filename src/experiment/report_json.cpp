// summary.json of a reproduction and the sweep's JSON; the structs' JSON forms are json.cpp's.
#include "softankle/experiment/report.hpp"

#include <nlohmann/json.hpp>

#include "json.hpp"
#include "report_runs.hpp"

namespace softankle::experiment {

using detail::has;
using detail::subject_runs;

std::string render_sweep_json(const SweepResult& s) { return nlohmann::json(s).dump(2) + "\n"; }

std::string render_summary_json(const ReproduceResult& r) {
  const auto& o = r.options;
  nlohmann::json j;
  nlohmann::json none = nlohmann::json::object();
  for (const auto& c : o.controllers) {
    if (const RunRecord* run = r.find(Experiment::kSineNoSubject, c)) none[c] = run->tracking;
  }
  if (has(r, Experiment::kSineNoSubject)) j["sine_no_subject"] = none;
  if (has(r, Experiment::kSineSubject)) {
    nlohmann::json subj = nlohmann::json::array();
    for (int k : o.subjects) {
      nlohmann::json e = {{"subject", k}};
      for (const auto& c : o.controllers) {
        if (const RunRecord* run = r.find(Experiment::kSineSubject, c, k)) e[c] = run->tracking;
      }
      subj.push_back(e);
    }
    j["sine_subjects"] = subj;
  }
  if (has(r, Experiment::kStep)) {
    nlohmann::json st = nlohmann::json::object();
    for (const auto& c : o.controllers) {
      const RunRecord* run = r.find(Experiment::kStep, c);
      if (run == nullptr || !run->step) continue;
      st[c] = *run->step;
    }
    j["step"] = st;
  }
  if (has(r, Experiment::kDisturbance)) {
    nlohmann::json d = nlohmann::json::object();
    for (const auto& c : o.controllers) {
      const RunRecord* run = r.find(Experiment::kDisturbance, c);
      if (run == nullptr) continue;
      nlohmann::json phases = nlohmann::json::array(), changes = nlohmann::json::array();
      for (std::size_t k = 0; k < run->phases.size(); ++k) {
        const PhaseResult& p = run->phases[k];
        phases.push_back(p);
        if (k >= 2) {
          const PhaseMetrics& prev = run->phases[k - 1].metrics;
          changes.push_back({{"from_phase", k}, {"to_phase", k + 1},
                             {"max_error_pct", percent_change(prev.max_error, p.metrics.max_error)},
                             {"recovery_time_pct", percent_change(prev.recovery_time_s, p.metrics.recovery_time_s)}});
        }
      }
      d[c] = {{"phases", phases}, {"changes", changes}};
    }
    j["disturbance"] = d;
  }
  if (has(r, Experiment::kSineNoSubject) || has(r, Experiment::kSineSubject)) {
    nlohmann::json t7 = nlohmann::json::object();
    for (const auto& c : o.controllers) {
      const Table7Row t = table7_row(r, c);
      nlohmann::json e = nlohmann::json::object();
      if (t.has_no_subject) e["no_subject"] = t.no_subject;
      if (t.has_subject) e["with_subject"] = t.with_subject;
      t7[c] = e;
    }
    if (r.uncertainty) {  // beside each figure, its interval over the calibrated sample: "me_pct_interval"
      for (const auto& uc : r.uncertainty->controllers) {
        for (const auto& [key, iv] : uc.table7) {
          const auto dot = key.find('.');
          t7[uc.controller][key.substr(0, dot)][key.substr(dot + 1) + "_interval"] = {
              {"median", iv.median}, {"p05", iv.p05}, {"p95", iv.p95}};
        }
      }
    }
    j["table7"] = t7;
  }
  nlohmann::json chat = nlohmann::json::object();
  for (const auto& c : o.controllers) {
    nlohmann::json e = nlohmann::json::object();
    for (Experiment x : {Experiment::kStep, Experiment::kSineNoSubject, Experiment::kDisturbance}) {
      if (const RunRecord* run = r.find(x, c)) e[to_string(x)] = run->chattering;
    }
    chat[c] = e;
  }
  j["chattering"] = chat;
  nlohmann::json obs = nlohmann::json::object();
  for (const auto& c : o.controllers) {
    nlohmann::json e = nlohmann::json::array();
    for (const RunRecord* run : subject_runs(r, c)) {
      e.push_back({{"subject", run->subject},
                   {"correlation", run->observer_correlation},
                   {"gain", run->observer_gain}});
    }
    if (!e.empty()) obs[c] = e;
  }
  if (!obs.empty()) j["observer"] = obs;
  if (r.sweep) j["sweep"] = *r.sweep;
  nlohmann::json runs = nlohmann::json::array();
  for (const auto& run : r.runs) runs.push_back(run);
  j["runs"] = runs;
  const auto& p = r.protocol;
  nlohmann::json phases = nlohmann::json::array();
  const auto onsets = phase_onsets_s(p);
  for (std::size_t k = 0; k < p.phases.size(); ++k) {
    phases.push_back({{"force_n", p.phases[k].force_n}, {"duration_s", p.phases[k].duration_s}, {"onset_s", onsets[k]}});
  }
  j["config"] = {{"version", r.version},
                 {"seed", p.seed},
                 {"frequency_hz", p.frequency_hz},
                 {"amplitude_deg", p.amplitude_deg},
                 {"approach_s", p.approach_s},
                 {"evaluated_periods", p.periods},
                 {"durations_s",
                  {{"step", step_duration_s(p)}, {"sine", sine_duration_s(p)}, {"disturbance", disturbance_duration_s(p)}}},
                 {"step_time_s", p.step_time_s},
                 {"step_target_deg", p.step_target_deg},
                 {"disturbance_phases", phases},
                 {"toe_point_m", {p.toe_point_m[0], p.toe_point_m[1], p.toe_point_m[2]}},
                 {"recovery_band_mm", p.recovery_band_mm},
                 {"step_band_fraction", p.step_band_fraction},
                 {"chattering_cutoff_hz", p.chattering_cutoff_hz},
                 {"control_period_s", r.control_period_s},
                 {"controllers", o.controllers},
                 {"subjects", o.subjects}};
  if (r.uncertainty) {
    const UncertaintyResult& u = *r.uncertainty;
    nlohmann::json uj = {{"sample", u.sample_file}, {"robots", u.sets}, {"seeds_per_robot", u.seeds},
                         {"runs", u.runs}, {"stopped_runs", u.stopped_runs}};  // no time: reproducible
    for (const auto& uc : u.controllers) {
      nlohmann::json figs = nlohmann::json::array();
      int covered = 0;
      for (const auto& f : uc.figures) {
        covered += f.covers();
        figs.push_back({{"name", f.name}, {"paper_bs_smc", f.paper}, {"median", f.interval.median},
                        {"p05", f.interval.p05}, {"p95", f.interval.p95}, {"paper_is_upper_bound", f.upper_bound},
                        {"covers_paper", f.covers()}});
      }
      uj["controllers"][uc.controller] = {{"figures", figs}, {"covered", covered}, {"of", uc.figures.size()}};
    }
    j["uncertainty"] = uj;
  }
  j["warnings"] = r.warnings;
  j["figures"] = r.figure_files;
  return j.dump(2) + "\n";
}

}  // namespace softankle::experiment

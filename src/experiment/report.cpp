// report.md of a reproduction and the sweep's Markdown section (summary.json: report_json.cpp).
#include "softankle/experiment/report.hpp"

#include <fmt/format.h>
#include <fmt/ranges.h>

#include <algorithm>
#include <cmath>
#include <limits>

#include "softankle/experiment/figures.hpp"
#include "report_runs.hpp"

namespace softankle::experiment {

namespace detail {

bool has(const ReproduceResult& r, Experiment e) {
  return std::find(r.options.experiments.begin(), r.options.experiments.end(), e) != r.options.experiments.end();
}

std::vector<const RunRecord*> subject_runs(const ReproduceResult& r, const std::string& c) {
  std::vector<const RunRecord*> v;
  for (int s : r.options.subjects) {
    if (const RunRecord* run = r.find(Experiment::kSineSubject, c, s)) v.push_back(run);
  }
  return v;
}

}  // namespace detail

using detail::has;
using detail::subject_runs;

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
const char* const kWithheld = "withheld";

std::string f2(double v) { return std::isfinite(v) ? fmt::format("{:.2f}", v) : "n/a"; }
std::string f3(double v) { return std::isfinite(v) ? fmt::format("{:.3f}", v) : "n/a"; }
std::string g3(double v) { return std::isfinite(v) ? fmt::format("{:.3g}", v) : "n/a"; }
std::string opt(double v) { return std::isfinite(v) ? f2(v) : "*"; }
std::string pct(double v) { return std::isfinite(v) ? fmt::format("{:+.1f} %", v) : "n/a"; }

std::string row(const std::vector<std::string>& cells) {
  std::string s = "|";
  for (const auto& c : cells) s += " " + c + " |";
  return s + "\n";
}
std::string rule(std::size_t n) {
  std::string s = "|";
  for (std::size_t k = 0; k < n; ++k) s += "---|";
  return s + "\n";
}

std::string sim_label(const std::string& c) { return display_name(c) + " (simulated)"; }

std::vector<std::string> actuator_cells(const TrackingMetrics& m) {
  return {f2(m.actuator_me_mm[0]), f2(m.actuator_me_mm[1]), f2(m.actuator_me_mm[2]),
          f2(m.actuator_ae_mm[0]), f2(m.actuator_ae_mm[1]), f2(m.actuator_ae_mm[2])};
}
std::vector<std::string> angle_cells(const TrackingMetrics& m) {
  return {f2(m.angle_me_deg[0]), f2(m.angle_me_deg[1]), f2(m.angle_ae_deg[0]), f2(m.angle_ae_deg[1]),
          f2(m.angle_rmsd_deg[0]), f2(m.angle_rmsd_deg[1])};
}
std::vector<std::string> cat(std::vector<std::string> a, const std::vector<std::string>& b) {
  a.insert(a.end(), b.begin(), b.end());
  return a;
}
std::vector<std::string> withheld(std::size_t n) { return std::vector<std::string>(n, kWithheld); }

TrackingMetrics mean_of(const std::vector<const RunRecord*>& runs) {
  TrackingMetrics m;
  if (runs.empty()) return m;
  const auto n = static_cast<double>(runs.size());
  for (const RunRecord* r : runs) {
    for (std::size_t i = 0; i < 3; ++i) {
      m.actuator_me_mm[i] += r->tracking.actuator_me_mm[i] / n;
      m.actuator_ae_mm[i] += r->tracking.actuator_ae_mm[i] / n;
      m.actuator_rmsd_mm[i] += r->tracking.actuator_rmsd_mm[i] / n;
    }
    for (std::size_t j = 0; j < 2; ++j) {
      m.angle_me_deg[j] += r->tracking.angle_me_deg[j] / n;
      m.angle_ae_deg[j] += r->tracking.angle_ae_deg[j] / n;
      m.angle_rmsd_deg[j] += r->tracking.angle_rmsd_deg[j] / n;
    }
  }
  return m;
}

std::string join(const std::vector<std::string>& parts, const char* sep) {
  return fmt::format("{}", fmt::join(parts, sep));
}

std::string command_line(const ReproduceOptions& o) {
  std::string s = "softankle reproduce --out " + o.out_dir;
  s += " --controllers " + join(o.controllers, ",");
  std::vector<std::string> ids;
  for (int k : o.subjects) ids.push_back(std::to_string(k));
  if (!ids.empty()) s += " --subjects " + join(ids, ",");
  if (!o.scenario_dir.empty()) s += " --scenarios " + o.scenario_dir;
  if (o.overrides.frequency_hz) s += fmt::format(" --frequency-hz {}", *o.overrides.frequency_hz);
  if (o.overrides.seed) s += fmt::format(" --seed {}", *o.overrides.seed);
  if (o.overrides.periods) s += fmt::format(" --periods {}", *o.overrides.periods);
  return s;
}

// ---- sections

std::string step_section(const ReproduceResult& r) {
  const PaperBaseline& p = paper_baseline();
  std::string s = "## Step response (paper section 4.1, Figure 5)\n\n";
  const auto& pr = r.protocol;
  s += fmt::format(
      "The desired pose jumps from the home pose to θ = {:g}°, φ = {:g}° at t = {:g} s; the run ends at {:g} s. Per "
      "actuator: delay = time to 10 % of the actuator's step; response time = time until the position enters, and "
      "stays in, a ±{:g} % band (of the largest actuator step, here ±{} mm); overshoot beyond the target; "
      "steady-state max error over the last 5 s; first in band = time until the position first enters the band. The "
      "table shows how fast each controller gets there and how still it then holds the pose. A controller that "
      "chatters across the band's edge keeps leaving it, so its response time runs to nearly the end of the run "
      "(\"not settled\" if it is outside at the end); its first entry is then the closer counterpart of the paper's "
      "≈ 1.5 s for BS-SMC, which the paper says always vibrated near the target.\n\n",
      pr.step_target_deg[0], pr.step_target_deg[1], pr.step_time_s, step_duration_s(pr),
      100.0 * pr.step_band_fraction,
      f2([&] {
        for (const auto& c : r.options.controllers) {
          if (const RunRecord* run = r.find(Experiment::kStep, c)) return run->step ? run->step->band_mm : kNaN;
        }
        return kNaN;
      }()));
  s += row({"Method", "Actuator", "Delay (s)", "Response time (s)", "First in band (s)", "Overshoot (mm)",
            "Steady-state max error (mm)"});
  s += rule(7);
  s += row({"BS-SMC (paper)", "all", fmt::format("< {:g}", p.step_delay_below_s),
            fmt::format("≈ {:g}", p.step_response_time_s), "", "*", fmt::format("{:g}", p.step_steady_max_error_mm)});
  s += row({"ABS-SMC (paper)", "all", fmt::format("< {:g}", p.step_delay_below_s), kWithheld, "", kWithheld,
            kWithheld});
  for (const auto& c : r.options.controllers) {
    const RunRecord* run = r.find(Experiment::kStep, c);
    if (run == nullptr || !run->step) continue;
    for (std::size_t i = 0; i < 3; ++i) {
      const StepMetrics& m = run->step->actuator[i];
      s += row({sim_label(c), std::to_string(i + 1), m.reached ? f2(m.delay_s) : "not reached",
                m.settled ? f2(m.response_time_s) : f2(m.response_time_s) + " (not settled)",
                m.entered ? f2(m.first_in_band_s) : "never", f2(m.overshoot), f2(m.steady_max_error)});
    }
  }
  s += "\nThe same figures for the platform's angles (band ±" + fmt::format("{:g}", 100.0 * pr.step_band_fraction) +
       " % of each angle's step):\n\n";
  s += row({"Method", "Angle", "Delay (s)", "Response time (s)", "First in band (s)", "Overshoot (deg)",
            "Steady-state max error (deg)"});
  s += rule(7);
  for (const auto& c : r.options.controllers) {
    const RunRecord* run = r.find(Experiment::kStep, c);
    if (run == nullptr || !run->step) continue;
    for (std::size_t j = 0; j < 2; ++j) {
      const StepMetrics& m = run->step->angle[j];
      s += row({sim_label(c), j == 0 ? "θ" : "φ", m.reached ? f2(m.delay_s) : "not reached",
                m.settled ? f2(m.response_time_s) : f2(m.response_time_s) + " (not settled)",
                m.entered ? f2(m.first_in_band_s) : "never", f2(m.overshoot), f2(m.steady_max_error)});
    }
  }
  return s + "\n";
}

std::string sine_section(const ReproduceResult& r) {
  const PaperBaseline& p = paper_baseline();
  const auto& pr = r.protocol;
  std::string s = "## Sine without subject (paper section 4.2, Tables 1 and 2, Figures 6 and 7)\n\n";
  s += fmt::format(
      "θ_d = {0:g} sin(2π f t)°, φ_d = {0:g} cos(2π f t)° with f = {1:g} Hz, no foot on the platform; a {2:g}-s "
      "minimum-jerk approach from the home pose, then {3} evaluated periods ({4:g}-{5:g} s).\n\n",
      pr.amplitude_deg, pr.frequency_hz, pr.approach_s, pr.periods, pr.approach_s, sine_duration_s(pr));
  s += "**Table 1.** Actuator position tracking errors, without subject. It shows how closely each muscle follows "
       "its desired length on the robot alone.\n\n";
  s += row({"Method", "ME A1 (mm)", "ME A2", "ME A3", "AE A1 (mm)", "AE A2", "AE A3"});
  s += rule(7);
  s += row({"BS-SMC (paper)", f2(p.actuator_me_mm[0]), f2(p.actuator_me_mm[1]), f2(p.actuator_me_mm[2]),
            f2(p.actuator_ae_mm[0]), f2(p.actuator_ae_mm[1]), f2(p.actuator_ae_mm[2])});
  s += row(cat({"ABS-SMC (paper)"}, withheld(6)));
  for (const auto& c : r.options.controllers) {
    if (const RunRecord* run = r.find(Experiment::kSineNoSubject, c)) {
      s += row(cat({sim_label(c)}, actuator_cells(run->tracking)));
    }
  }
  s += "\n**Table 2.** End-effector angle tracking errors, without subject (RMSD, not in the paper's table, is "
       "added for Table 7). It shows the same tracking in the platform's angles.\n\n";
  s += row({"Method", "ME θ (deg)", "ME φ", "AE θ (deg)", "AE φ", "RMSD θ (deg)", "RMSD φ"});
  s += rule(7);
  s += row({"BS-SMC (paper)", f2(p.angle_me_deg[0]), f2(p.angle_me_deg[1]), f2(p.angle_ae_deg[0]),
            f2(p.angle_ae_deg[1]), "*", "*"});
  s += row(cat({"ABS-SMC (paper)"}, withheld(6)));
  for (const auto& c : r.options.controllers) {
    if (const RunRecord* run = r.find(Experiment::kSineNoSubject, c)) {
      s += row(cat({sim_label(c)}, angle_cells(run->tracking)));
    }
  }
  return s + "\n";
}

std::string subjects_section(const ReproduceResult& r) {
  const PaperBaseline& p = paper_baseline();
  std::string s = "## Sine with the subjects (paper section 4.3, Tables 4 and 5, Figures 8-10)\n\n";
  s += "The same sine with each subject of Table 3 strapped on, relaxed (passive training): the subject's passive "
       "ankle impedance (drawn from the seed, scaled with body weight) and the foot's mass are the disturbance.\n\n";
  s += "**Table 4.** Actuator position tracking errors with the subjects. It shows how much each controller's "
       "errors grow when a foot is on the platform, subject by subject.\n\n";
  s += row({"Subject", "Method", "ME A1 (mm)", "ME A2", "ME A3", "AE A1 (mm)", "AE A2", "AE A3"});
  s += rule(8);
  for (int k : r.options.subjects) {
    const auto u = static_cast<std::size_t>(k - 1);
    s += row({std::to_string(k), "BS-SMC (paper)", f2(p.subject_actuator_me_mm[u][0]),
              f2(p.subject_actuator_me_mm[u][1]), f2(p.subject_actuator_me_mm[u][2]),
              f2(p.subject_actuator_ae_mm[u][0]), f2(p.subject_actuator_ae_mm[u][1]),
              f2(p.subject_actuator_ae_mm[u][2])});
    s += row(cat({std::to_string(k), "ABS-SMC (paper)"}, withheld(6)));
    for (const auto& c : r.options.controllers) {
      if (const RunRecord* run = r.find(Experiment::kSineSubject, c, k)) {
        s += row(cat({std::to_string(k), sim_label(c)}, actuator_cells(run->tracking)));
      }
    }
  }
  for (const auto& c : r.options.controllers) {
    const auto runs = subject_runs(r, c);
    if (!runs.empty()) s += row(cat({"mean", sim_label(c)}, actuator_cells(mean_of(runs))));
  }
  s += "\n**Table 5.** End-effector angle tracking errors with the subjects (RMSD added for Table 7). It shows the "
       "same in the platform's angles.\n\n";
  s += row({"Subject", "Method", "ME θ (deg)", "ME φ", "AE θ (deg)", "AE φ", "RMSD θ (deg)", "RMSD φ"});
  s += rule(8);
  for (int k : r.options.subjects) {
    const auto u = static_cast<std::size_t>(k - 1);
    s += row({std::to_string(k), "BS-SMC (paper)", f2(p.subject_angle_me_deg[u][0]), f2(p.subject_angle_me_deg[u][1]),
              f2(p.subject_angle_ae_deg[u][0]), f2(p.subject_angle_ae_deg[u][1]), "*", "*"});
    s += row(cat({std::to_string(k), "ABS-SMC (paper)"}, withheld(6)));
    for (const auto& c : r.options.controllers) {
      if (const RunRecord* run = r.find(Experiment::kSineSubject, c, k)) {
        s += row(cat({std::to_string(k), sim_label(c)}, angle_cells(run->tracking)));
      }
    }
  }
  for (const auto& c : r.options.controllers) {
    const auto runs = subject_runs(r, c);
    if (!runs.empty()) s += row(cat({"mean", sim_label(c)}, angle_cells(mean_of(runs))));
  }
  // Growth against the robot alone.
  s += "\nGrowth of the errors with a subject (mean over the subjects' runs against the run without subject, worst "
       "angle ME and mean angle AE):\n\n";
  s += row({"Method", "ME without (deg)", "ME with (deg)", "AE without (deg)", "AE with (deg)"});
  s += rule(5);
  for (const auto& c : r.options.controllers) {
    const RunRecord* none = r.find(Experiment::kSineNoSubject, c);
    const auto runs = subject_runs(r, c);
    if (none == nullptr || runs.empty()) continue;
    const TrackingMetrics m = mean_of(runs);
    s += row({sim_label(c), f2(std::max(none->tracking.angle_me_deg[0], none->tracking.angle_me_deg[1])),
              f2(std::max(m.angle_me_deg[0], m.angle_me_deg[1])),
              f2(0.5 * (none->tracking.angle_ae_deg[0] + none->tracking.angle_ae_deg[1])),
              f2(0.5 * (m.angle_ae_deg[0] + m.angle_ae_deg[1]))});
  }
  // The observer.
  std::string obs;
  for (const auto& c : r.options.controllers) {
    for (const RunRecord* run : subject_runs(r, c)) {
      if (run->observer_correlation[0] == 0.0 && run->observer_correlation[1] == 0.0) continue;
      obs += row({sim_label(c), std::to_string(run->subject), f2(run->observer_correlation[0]),
                  f2(run->observer_correlation[1]), f2(run->observer_gain[0]), f2(run->observer_gain[1])});
    }
  }
  if (!obs.empty()) {
    s += "\nThe disturbance observer against the subject's actual torque on the platform (the paper: the estimate "
         "follows a pattern similar to the sinusoidal trajectory). Correlation of τ̂_d with the subject's torque, and "
         "the least-squares gain of τ̂_d on it (1: the estimate holds the whole torque; the rest of τ̂_d is the "
         "robot's own model error):\n\n";
    s += row({"Method", "Subject", "corr θ", "corr φ", "gain θ", "gain φ"});
    s += rule(6);
    s += obs;
  }
  return s + "\n";
}

std::string disturbance_section(const ReproduceResult& r) {
  const PaperBaseline& p = paper_baseline();
  const auto& pr = r.protocol;
  std::string s = "## Sudden external resistance (paper section 4.4, Table 6, Figure 11)\n\n";
  s += fmt::format(
      "θ_d = 0, φ_d = {:g} cos(2π f t)°, f = {:g} Hz, one cycle per phase after the approach. The force acts at the "
      "toe (r' = [{:g}, {:g}, {:g}] m) along Z from the crest of φ_d on, its sign opposing the toe's desired motion "
      "(a hand holding the toe back). Each controller drives the whole robot in its own run under identical "
      "conditions (in the paper one drove actuators 1 and 2 and the other actuator 3 at the same time). Per phase: "
      "the largest actuator error over the cycle, and the recovery time from the onset until that error is back "
      "within the band and stays there to the end of the cycle. The band is ±{:g} mm, or the largest error of the "
      "phase without resistance when that is larger (the controller's undisturbed error: it cannot recover below "
      "it); the band used is in the table.\n\n",
      pr.amplitude_deg, pr.frequency_hz, pr.toe_point_m[0], pr.toe_point_m[1], pr.toe_point_m[2], pr.recovery_band_mm);
  s += "**Table 6.** The phases as run.\n\n";
  s += row({"Phase", "Resistance", "Size (N)", "Duration (s)", "Onset (s)"});
  s += rule(5);
  const auto onsets = phase_onsets_s(pr);
  for (std::size_t k = 0; k < pr.phases.size(); ++k) {
    const auto& ph = pr.phases[k];
    const bool on = ph.force_n > 0.0 && ph.duration_s > 0.0;
    static const char* names[] = {"i", "ii", "iii", "iv", "v", "vi", "vii", "viii"};
    s += row({fmt::format("Phase {}", names[k]), on ? "Applied" : "None", fmt::format("{:g}", ph.force_n),
              fmt::format("{:g}", ph.duration_s), on ? f2(onsets[k]) : "-"});
  }
  s += "\nResults: how large the error gets under each resistance, how quickly each controller is back on the "
       "trajectory, and how both change from one phase to the next (the paper's BS-SMC: phase ii, then the changes "
       "ii → iii and iii → iv).\n\n";
  s += row({"Method", "Phase", "Max error (mm)", "Recovery time (s)", "Band (mm)", "Change of max error",
            "Change of recovery time"});
  s += rule(7);
  s += row({"BS-SMC (paper)", "ii", f2(p.phase2_max_error_mm), f2(p.phase2_recovery_time_s), "", "", ""});
  s += row({"BS-SMC (paper)", "iii", "", "", "", pct(p.change23_max_error_pct), pct(p.change23_recovery_pct)});
  s += row({"BS-SMC (paper)", "iv", "", "", "", pct(p.change34_max_error_pct), pct(p.change34_recovery_pct)});
  s += row({"ABS-SMC (paper)", "ii-iv", kWithheld, kWithheld, "", kWithheld, kWithheld});
  static const char* names[] = {"i", "ii", "iii", "iv", "v", "vi", "vii", "viii"};
  for (const auto& c : r.options.controllers) {
    const RunRecord* run = r.find(Experiment::kDisturbance, c);
    if (run == nullptr) continue;
    for (std::size_t k = 0; k < run->phases.size(); ++k) {
      const PhaseMetrics& m = run->phases[k].metrics;
      std::string d_me, d_rt;
      if (k >= 2) {
        const PhaseMetrics& prev = run->phases[k - 1].metrics;
        d_me = pct(percent_change(prev.max_error, m.max_error));
        d_rt = pct(percent_change(prev.recovery_time_s, m.recovery_time_s));
      }
      s += row({sim_label(c), names[k], f2(m.max_error),
                m.recovered ? f2(m.recovery_time_s) : "> " + f2(m.recovery_time_s) + " (not recovered)",
                f2(run->phases[k].band_mm), d_me, d_rt});
    }
  }
  return s + "\n";
}

std::string chattering_section(const ReproduceResult& r) {
  std::string body;
  for (Experiment e : {Experiment::kStep, Experiment::kSineNoSubject}) {
    for (const auto& c : r.options.controllers) {
      const RunRecord* run = r.find(e, c);
      if (run == nullptr) continue;
      body += row({sim_label(c), e == Experiment::kStep ? "step, last 5 s" : "sine without subject",
                   g3(run->chattering.mean_valve_second_difference_v),
                   g3(run->chattering.mean_pressure_hf_power_bar2)});
    }
  }
  if (body.empty()) return "";
  std::string s = "## Chattering\n\n";
  s += fmt::format(
      "The paper reports visible chattering of BS-SMC near the target and that ABS-SMC greatly reduces it. Index: "
      "the mean absolute second difference of the valve voltages, and the power of the pressure commands above "
      "{:g} Hz (mean over the three valves; lower is better). The table shows how much each controller shakes its "
      "valves.\n\n",
      r.protocol.chattering_cutoff_hz);
  s += row({"Method", "Run", "Valve second difference (V)", "Pressure power > cutoff (bar²)"});
  s += rule(4);
  return s + body + "\n";
}

std::string table7_section(const ReproduceResult& r) {
  std::string s = "## Table 7: against published controllers\n\n";
  s += "ME and AE in percent of the angle's desired peak-to-peak range (20° for the ±10° sine), the worse of θ and "
       "φ, and with subjects the worst subject; RMSD in degrees, likewise the worst; * not reported. The paper's "
       "BS-SMC row is computed the same way from its Tables 2 and 5. The table places the simulated controllers "
       "among the published ones.\n\n";
  s += row({"Literature", "ME % (no subject)", "AE %", "RMSD (deg)", "ME % (with subject)", "AE %", "RMSD (deg)"});
  s += rule(7);
  for (const auto& peer : table7_peers()) {
    s += row({fmt::format("{} {}", peer.reference, peer.method), opt(peer.me_pct_no_subject),
              opt(peer.ae_pct_no_subject), opt(peer.rmsd_deg_no_subject), opt(peer.me_pct_subject),
              opt(peer.ae_pct_subject), opt(peer.rmsd_deg_subject)});
  }
  const PaperBaseline& p = paper_baseline();
  double me_s = 0.0, ae_s = 0.0;
  for (int k = 0; k < 5; ++k) {
    for (int j = 0; j < 2; ++j) {
      me_s = std::max(me_s, p.subject_angle_me_deg[static_cast<std::size_t>(k)][static_cast<std::size_t>(j)]);
      ae_s = std::max(ae_s, p.subject_angle_ae_deg[static_cast<std::size_t>(k)][static_cast<std::size_t>(j)]);
    }
  }
  s += row({"Ai et al. 2018, BS-SMC (from Tables 2 and 5)",
            f2(100.0 * std::max(p.angle_me_deg[0], p.angle_me_deg[1]) / 20.0),
            f2(100.0 * std::max(p.angle_ae_deg[0], p.angle_ae_deg[1]) / 20.0), "*", f2(100.0 * me_s / 20.0),
            f2(100.0 * ae_s / 20.0), "*"});
  s += row(cat({"Ai et al. 2018, current study (ABS-SMC)"}, withheld(6)));
  std::string means;
  for (const auto& c : r.options.controllers) {
    const Table7Row t = table7_row(r, c);
    if (!t.has_no_subject && !t.has_subject) continue;
    auto cell = [](bool ok, double v) { return ok ? f2(v) : std::string("-"); };
    s += row({"this simulation, " + display_name(c), cell(t.has_no_subject, t.no_subject.me_pct),
              cell(t.has_no_subject, t.no_subject.ae_pct), cell(t.has_no_subject, t.no_subject.rmsd_deg),
              cell(t.has_subject, t.with_subject.me_pct), cell(t.has_subject, t.with_subject.ae_pct),
              cell(t.has_subject, t.with_subject.rmsd_deg)});
    means += row({display_name(c), cell(t.has_no_subject, t.no_subject.mean_me_pct),
                  cell(t.has_no_subject, t.no_subject.mean_ae_pct), cell(t.has_no_subject, t.no_subject.mean_rmsd_deg),
                  cell(t.has_subject, t.with_subject.mean_me_pct), cell(t.has_subject, t.with_subject.mean_ae_pct),
                  cell(t.has_subject, t.with_subject.mean_rmsd_deg)});
  }
  if (!means.empty()) {
    s += "\nThe means beside them (over both axes, and with subjects over the subjects too):\n\n";
    s += row({"Method", "mean ME % (no subject)", "mean AE %", "mean RMSD (deg)", "mean ME % (with subject)",
              "mean AE %", "mean RMSD (deg)"});
    s += rule(7);
    s += means;
  }
  return s + "\n";
}

std::string uncertainty_section(const ReproduceResult& r) {
  const UncertaintyResult& u = *r.uncertainty;
  std::string s = "## Uncertainty: the calibrated sample\n\n";
  s += fmt::format(
      "The experiments again on each of the {} robots of the calibrated sample (`{}`, docs/calibration.md) with "
      "{} each: {} robot-seed pairs, {} runs ({} stopped by the supervisor, their figures of the rows before "
      "the stop), {:.0f} s. Each figure as median [5 %, 95 %] over the pairs. The default robot's figures are the "
      "tables above. The BS-SMC intervals are checked against the paper's BS-SMC figures; the ABS-SMC intervals are "
      "the simulated robot's prediction (nothing of ABS-SMC was calibrated).\n\n",
      u.sets, u.sample_file, u.seeds == 1 ? std::string("its own seed") : fmt::format("{} seeds", u.seeds),
      u.sets * u.seeds, u.runs, u.stopped_runs, u.wall_s);
  auto iv = [](const Interval& i) {
    return std::isfinite(i.median) ? fmt::format("{:.2f} [{:.2f}, {:.2f}]", i.median, i.p05, i.p95) : std::string("-");
  };
  auto find = [](const UncertaintyResult::Controller& c, const std::string& key) {
    for (const auto& [k, v] : c.table7) {
      if (k == key) return v;
    }
    Interval none;
    none.median = none.p05 = none.p95 = std::numeric_limits<double>::quiet_NaN();
    return none;
  };
  const bool table7 = !u.controllers.empty() && !u.controllers.front().table7.empty();
  if (table7) {
    s += "Table 7 over the sample:\n\n";
    s += row({"Method", "ME % (no subject)", "AE %", "RMSD (deg)", "ME % (with subject)", "AE %", "RMSD (deg)"});
    s += rule(7);
  }
  for (const auto& c : u.controllers) {
    if (!table7) break;
    s += row({"this simulation, " + display_name(c.controller), iv(find(c, "no_subject.me_pct")),
              iv(find(c, "no_subject.ae_pct")), iv(find(c, "no_subject.rmsd_deg")), iv(find(c, "with_subject.me_pct")),
              iv(find(c, "with_subject.ae_pct")), iv(find(c, "with_subject.rmsd_deg"))});
  }
  for (const auto& c : u.controllers) {
    int covered = 0;
    for (const auto& f : c.figures) covered += f.covers();
    s += fmt::format("\n{} over the sample, every figure the paper publishes for BS-SMC (the paper's BS-SMC beside{}):\n\n",
                     display_name(c.controller),
                     c.controller == "bs-smc"
                         ? fmt::format("; its 90 % interval covers {} of the {} published figures", covered,
                                       c.figures.size())
                         : std::string(", for scale only"));
    s += row({"Figure", "paper (BS-SMC)", "median [5 %, 95 %]", c.controller == "bs-smc" ? "covered" : ""});
    s += rule(4);
    for (const auto& f : c.figures) {
      s += row({f.name, (f.upper_bound ? "< " : "") + f2(f.paper), iv(f.interval),
                c.controller == "bs-smc" ? (f.covers() ? "yes" : (f.interval.p05 > f.paper ? "no: above" : "no: below"))
                                         : ""});
    }
  }
  return s + "\n";
}

std::string figures_section(const ReproduceResult& r) {
  if (r.figure_files.empty()) return "";
  std::string s = "## Figures\n\n";
  for (const auto& f : figure_list(r)) {
    if (std::find(r.figure_files.begin(), r.figure_files.end(), f.file) == r.figure_files.end()) continue;
    s += fmt::format("![{}]({})\n\n*{}*\n\n", f.id, f.file, f.caption);
  }
  return s;
}

std::string runs_section(const ReproduceResult& r) {
  std::string s = "## Runs\n\n";
  s += fmt::format("{} runs, each its own simulated robot (the same seed), run in parallel; the result does not "
                   "depend on the number of threads. Saturation counts are control periods with the flag raised.\n\n",
                   r.runs.size());
  s += row({"Run", "Controller", "Log", "Supervisor", "Clipped (rate/pressure/force)", "Force saturated",
            "Pressure saturated", "Observer bound"});
  s += rule(8);
  for (const auto& run : r.runs) {
    const SupervisorOutcome& sv = run.supervisor;
    const std::string supervisor =
        sv.stopped() ? fmt::format("**stopped the run** at {:.3f} s: {}", sv.t_s, sv.text) : "ran to the end";
    s += row({run.name + (run.completed ? "" : " †"), run.controller,
              run.log_path.empty() ? "-" : "[" + run.log_path + "](" + run.log_path + ")", supervisor,
              fmt::format("{}/{}/{}", sv.clipped_cycles[0], sv.clipped_cycles[1], sv.clipped_cycles[2]),
              std::to_string(run.force_saturated), std::to_string(run.pressure_saturated),
              std::to_string(run.observer_bound)});
  }
  return s + "\n";
}

}  // namespace

const PaperBaseline& paper_baseline() {
  static const PaperBaseline p;
  return p;
}

const std::vector<Table7Peer>& table7_peers() {
  static const std::vector<Table7Peer> peers{
      {"[9]", "Meng et al., robust iterative feedback tuning", 11.18, kNaN, 1.35, 12.48, kNaN, 1.40},
      {"[18]", "Jamwal et al., fuzzy-based disturbance observer", kNaN, kNaN, kNaN, 22.93, 6.43, kNaN},
      {"[53]", "Zhang et al., adaptive patient-cooperative control", kNaN, kNaN, kNaN, kNaN, kNaN, 2.34},
      {"[54]", "Su et al., chattering-mitigation robust variable control", kNaN, kNaN, kNaN, 15.00, kNaN, kNaN},
  };
  return peers;
}

Table7Row table7_row(const ReproduceResult& r, const std::string& c) {
  Table7Row t;
  if (const RunRecord* none = r.find(Experiment::kSineNoSubject, c)) {
    t.has_no_subject = true;
    t.no_subject = percent_metrics(std::span<const TrackingMetrics>(&none->tracking, 1),
                                   std::span<const std::array<double, 2>>(&none->desired_range_deg, 1));
  }
  std::vector<TrackingMetrics> ms;
  std::vector<std::array<double, 2>> ranges;
  for (const RunRecord* run : subject_runs(r, c)) {
    ms.push_back(run->tracking);
    ranges.push_back(run->desired_range_deg);
  }
  if (!ms.empty()) {
    t.has_subject = true;
    t.with_subject = percent_metrics(ms, ranges);
  }
  return t;
}

std::string render_report(const ReproduceResult& r) {
  const auto& o = r.options;
  std::string s = "# The paper's experiments on the simulated robot\n\n";
  s += fmt::format("softankle {}, `{}`: seed {}, sine frequency {:g} Hz, controllers {}, control period {:g} ms. "
                   "Protocols, metric definitions and this report's layout: docs/experiments.md; summary.json holds "
                   "every figure below.\n\n",
                   r.version, command_line(o), r.protocol.seed, r.protocol.frequency_hz,
                   [&] {
                     std::vector<std::string> names;
                     for (const auto& c : o.controllers) names.push_back(display_name(c));
                     return join(names, ", ");
                   }(),
                   1e3 * r.control_period_s);
  s += "**Read this first.** The rows marked *(paper)* are the published figures of Ai et al. (Sensors 2018): the "
       "baseline BS-SMC's rows are the calibration target of the default simulated robot; the proposed ABS-SMC's "
       "published figures are withheld and shown as \"withheld\". The ABS-SMC figures of this simulation are a "
       "prediction of the simulated robot, not tuned to any target. Every controller runs on the same simulated "
       "robot with the same seed, the same subjects and the same disturbances. The paper prints f = 10 Hz for the "
       "sine, which no valve-driven muscle can follow; the default here is 0.1 Hz (a 10-s period).\n\n";
  if (!r.warnings.empty()) {
    s += "**Warnings.**\n\n";
    for (const auto& w : r.warnings) s += "- " + w + "\n";
    s += "\n";
  }
  if (has(r, Experiment::kStep)) s += step_section(r);
  if (has(r, Experiment::kSineNoSubject)) s += sine_section(r);
  if (has(r, Experiment::kSineSubject)) s += subjects_section(r);
  if (has(r, Experiment::kDisturbance)) s += disturbance_section(r);
  s += chattering_section(r);
  if (has(r, Experiment::kSineNoSubject) || has(r, Experiment::kSineSubject)) s += table7_section(r);
  if (r.sweep) s += render_sweep_markdown(*r.sweep, std::find(r.figure_files.begin(), r.figure_files.end(),
                                                              "figures/sweep.png") != r.figure_files.end()
                                                        ? "figures/sweep.png"
                                                        : "");
  if (r.uncertainty) s += uncertainty_section(r);
  s += figures_section(r);
  s += runs_section(r);
  return s;
}

std::string render_sweep_markdown(const SweepResult& sw, const std::string& figure_file) {
  std::string s = "## Frequency sweep (sine without subject)\n\n";
  s += fmt::format(
      "The paper's sine without subject at each frequency. Tracking is said to break down at the lowest frequency "
      "where the worst-axis ME exceeds {:g} % of the peak-to-peak range (or the run leaves the physical range). The "
      "amplitude ratio and phase lag are those of the fitted sine of the measured φ against the desired one. The "
      "table shows where each controller stops following.\n\n",
      sw.breakdown_me_pct);
  for (const auto& [c, f] : sw.breakdown_hz) {
    s += fmt::format("- {}: {}\n", display_name(c),
                     f > 0.0 ? fmt::format("breaks down at {:.3g} Hz", f) : std::string("does not break down in the sweep"));
  }
  s += "\n";
  s += row({"Method", "f (Hz)", "ME % (worst axis)", "AE %", "RMSD (deg)", "amplitude ratio θ", "amplitude ratio φ",
            "phase lag φ (deg)"});
  s += rule(8);
  for (const auto& p : sw.points) {
    if (!p.ok) {
      s += row({display_name(p.controller), fmt::format("{:.3g}", p.frequency_hz), "failed: " + p.error, "", "", "", "",
                ""});
      continue;
    }
    s += row({display_name(p.controller), fmt::format("{:.3g}", p.frequency_hz), f2(p.percent.me_pct),
              f2(p.percent.ae_pct), f2(p.percent.rmsd_deg), f3(p.amplitude_ratio[0]), f3(p.amplitude_ratio[1]),
              f2(p.phase_lag_deg[1])});
  }
  if (!figure_file.empty()) s += fmt::format("\n![sweep]({})\n", figure_file);
  return s + "\n";
}

}  // namespace softankle::experiment

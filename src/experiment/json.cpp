#include "json.hpp"

namespace softankle::experiment {

namespace {

/// One array a field of StepMetrics, over the axes; the signal-unit fields named with `unit` ("mm" or "deg").
template <std::size_t N>
nlohmann::json step_axes_json(const std::array<StepMetrics, N>& s, const std::string& unit) {
  nlohmann::json j;
  nlohmann::json d = nlohmann::json::array(), rt = nlohmann::json::array(), fb = nlohmann::json::array(),
                 os = nlohmann::json::array(), ss = nlohmann::json::array(), reached = nlohmann::json::array(),
                 settled = nlohmann::json::array();
  for (const StepMetrics& m : s) {
    d.push_back(m.delay_s);
    rt.push_back(m.response_time_s);
    fb.push_back(m.first_in_band_s);
    os.push_back(m.overshoot);
    ss.push_back(m.steady_max_error);
    reached.push_back(m.reached);
    settled.push_back(m.settled);
  }
  j["delay_s"] = d;
  j["response_time_s"] = rt;
  j["first_in_band_s"] = fb;
  j["reached"] = reached;
  j["settled"] = settled;
  j["overshoot_" + unit] = os;
  j["steady_max_error_" + unit] = ss;
  return j;
}

}  // namespace

void to_json(nlohmann::json& j, const SupervisorOutcome& s) {
  j = {{"state", s.state},
       {"rule", s.rule},
       {"text", s.text},
       {"t_s", optional_time(s.t_s)},
       {"vented_t_s", optional_time(s.vented_t_s)},
       {"during_stop", s.during_stop.empty() ? nlohmann::json(nullptr) : nlohmann::json(s.during_stop)},
       {"clipped_cycles",
        {{"rate", s.clipped_cycles[0]}, {"pressure", s.clipped_cycles[1]}, {"force", s.clipped_cycles[2]}}},
       {"held_cycles", s.held_cycles}};
}

void to_json(nlohmann::json& j, const TrackingMetrics& m) {
  j = {{"actuator_me_mm", m.actuator_me_mm},     {"actuator_ae_mm", m.actuator_ae_mm},
       {"actuator_rmsd_mm", m.actuator_rmsd_mm}, {"angle_me_deg", m.angle_me_deg},
       {"angle_ae_deg", m.angle_ae_deg},         {"angle_rmsd_deg", m.angle_rmsd_deg}};
}

void to_json(nlohmann::json& j, const PercentMetrics& p) {
  j = {{"me_pct", p.me_pct},           {"ae_pct", p.ae_pct},           {"rmsd_deg", p.rmsd_deg},
       {"mean_me_pct", p.mean_me_pct}, {"mean_ae_pct", p.mean_ae_pct}, {"mean_rmsd_deg", p.mean_rmsd_deg}};
}

void to_json(nlohmann::json& j, const StepResult& s) {
  j = step_axes_json(s.actuator, "mm");
  j["band_mm"] = s.band_mm;
  j["angle"] = step_axes_json(s.angle, "deg");
}

void to_json(nlohmann::json& j, const PhaseResult& p) {
  j = {{"max_error_mm", p.metrics.max_error},
       {"recovery_time_s", p.metrics.recovery_time_s},
       {"recovered", p.metrics.recovered},
       {"band_mm", p.band_mm},
       {"force_n", p.phase.force_n},
       {"duration_s", p.phase.duration_s},
       {"onset_s", p.onset_s},
       {"end_s", p.end_s}};
}

void to_json(nlohmann::json& j, const ChatteringIndex& c) {
  j = {{"valve_second_difference_v", c.mean_valve_second_difference_v},
       {"pressure_hf_power_bar2", c.mean_pressure_hf_power_bar2}};
}

void to_json(nlohmann::json& j, const SweepPoint& p) {
  j = {{"controller", p.controller}, {"frequency_hz", p.frequency_hz}, {"ok", p.ok}};
  if (p.ok) {
    j["metrics"] = p.tracking;
    j["me_pct"] = p.percent.me_pct;
    j["ae_pct"] = p.percent.ae_pct;
    j["rmsd_deg"] = p.percent.rmsd_deg;
    j["amplitude_ratio"] = p.amplitude_ratio;
    j["phase_lag_deg"] = p.phase_lag_deg;
  } else {
    j["error"] = p.error;
  }
}

void to_json(nlohmann::json& j, const SweepResult& s) {
  nlohmann::json bd = nlohmann::json::object();
  for (const auto& [c, f] : s.breakdown_hz) bd[c] = f > 0.0 ? nlohmann::json(f) : nlohmann::json(nullptr);
  j = {{"breakdown_me_pct", s.breakdown_me_pct}, {"breakdown_hz", bd}, {"points", s.points}};
}

void to_json(nlohmann::json& j, const RunRecord& run) {
  j = {{"name", run.name},
       {"experiment", to_string(run.experiment)},
       {"controller", run.controller},
       {"subject", run.subject},
       {"log", run.log_path},
       {"completed", run.completed},
       {"supervisor", run.supervisor},
       {"evaluated_window_s", {run.tracking.from_s, run.tracking.to_s}},
       {"desired_range_deg", run.desired_range_deg},
       {"force_saturated", run.force_saturated},
       {"pressure_saturated", run.pressure_saturated},
       {"observer_bound", run.observer_bound},
       {"plant_nonfinite", run.plant_nonfinite}};
}

}  // namespace softankle::experiment

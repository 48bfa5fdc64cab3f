#include "softankle/experiment/simulate.hpp"

#include <filesystem>

#include "softankle/config/loader.hpp"
#include "softankle/control/smc.hpp"
#include "softankle/core/error.hpp"
#include "softankle/experiment/output.hpp"
#include "softankle/model/muscle.hpp"
#include "softankle/runtime/sim_backend.hpp"
#include "json.hpp"

namespace softankle::experiment {

namespace {
nlohmann::json vec_json(const Vec2& v) { return {v[0], v[1]}; }
nlohmann::json vec_json(const Vec3& v) { return {v[0], v[1], v[2]}; }

std::string text_of(const std::array<char, 64>& a) {
  std::size_t n = 0;
  while (n < a.size() && a[n] != '\0') ++n;
  return std::string(a.data(), n);
}
}  // namespace

SupervisorOutcome supervisor_outcome(const runtime::LoopStats& stats) {
  SupervisorOutcome o;
  const runtime::FaultEvent& f = stats.first_fault;
  if (f.any()) {
    o.state = stats.faults > 0 ? "vented" : "ramp-down";
    o.rule = f.rule != runtime::FaultCode::kNone ? runtime::to_string(f.rule) : "hardware";
    o.text = text_of(f.text);
    o.t_s = f.detect_t_s;
    o.vented_t_s = f.vented_t_s;
  }
  if (stats.stop_fault.any()) o.during_stop = text_of(stats.stop_fault.text);
  o.clipped_cycles = stats.clipped_cycles;
  o.held_cycles = stats.held_cycles;
  return o;
}

SimulateOutcome simulate(const SimulateRequest& req, const runtime::ControllerMaker& maker,
                         const std::function<void(double)>& progress) {
  config::check_overrides(req.overrides);
  return simulate(config::load_scenario(req.scenario_path, config::overrides_of(req.overrides, "scenario")), req, maker,
                  progress);
}

SimulateOutcome simulate(const sim::Scenario& scenario_in, const SimulateRequest& req,
                         const runtime::ControllerMaker& maker, const std::function<void(double)>& progress) {
  sim::Scenario scenario = scenario_in;
  if (req.has_seed_override) scenario.seed = req.seed_override;
  SimulateOutcome out;
  config::check_overrides(req.overrides);
  out.setup = config::prepare_run(scenario, req.overrides);
  runtime::RunPlan plan = runtime::plan_run(out.setup, req.controller, req.controller_file, maker);
  if (!req.out_dir.empty()) prepare_output_dir(req.out_dir, {"log.csv", "summary.json"}, req.overwrite);
  out.controller = plan.controller_name;
  if (plan.trajectory) out.trajectory = plan.trajectory->describe();
  if (const auto* smc = dynamic_cast<const control::SmcController*>(plan.controller.get())) {
    out.adaptive_law = control::to_string(smc->adaptive_law());
  }

  // The one loop on simulated time, the simulated robot behind the hardware interface.
  runtime::SimulatedClock clock;
  runtime::SimBackendOptions backend;
  backend.patient_path = plan.trajectory_ptr();  // the patient's own effort follows the run's trajectory
  runtime::SimBackend robot(out.setup, clock, backend);
  const double from_s = scenario.evaluate_from_s, to_s = scenario.duration_s;
  runtime::MemorySink memory(req.keep_records ? runtime::record_capacity(plan) : 0);
  // A periodic trajectory's frequency response too (the fitted amplitude ratio and phase lag at its frequency, time
  // counted from the end of its approach, as the frequency sweep reads them).
  const double sine_f = scenario.trajectory ? scenario.trajectory->frequency_hz() : 0.0;
  TrackingMetricsSink metrics = sine_f > 0.0
                                    ? TrackingMetricsSink(from_s, to_s, sine_f, scenario.trajectory->approach_s)
                                    : TrackingMetricsSink(from_s, to_s);
  runtime::TeeSink sink(req.keep_records ? static_cast<runtime::RecordSink*>(&memory) : nullptr, &metrics);
  runtime::Loop loop(plan.loop, clock, robot, *plan.controller, plan.supervisor, plan.trajectory_ptr(),
                     req.keep_records ? static_cast<runtime::RecordSink*>(&sink) : &metrics);
  runtime::ProgressScript script(scenario.duration_s, progress);
  if (progress) loop.set_script(&script);
  std::string err;
  if (!loop.prepare(&err)) throw Error(err);
  out.reason = loop.run();
  robot.shutdown();
  if (progress) progress(1.0);
  out.stats = loop.stats();
  out.health = robot.health();
  out.supervisor = supervisor_outcome(out.stats);
  out.plant_nonfinite = robot.plant().state().health_nonfinite;
  out.rows = memory.take_rows();
  const bool closed_loop = plan.trajectory.has_value();
  if (closed_loop) out.metrics = metrics.metrics();

  nlohmann::json j;
  j["scenario"] = scenario.name;
  j["scenario_file"] = scenario.file;
  j["controller"] = out.controller;
  j["seed"] = scenario.seed;
  if (!req.overrides.empty()) {  // the changed values, as given (a run without them keeps its summary unchanged)
    j["overrides"] = nlohmann::json::object();
    for (const auto& o : req.overrides) j["overrides"][o.key] = o.value;
  }
  j["duration_s"] = scenario.duration_s;
  j["control_period_s"] = plan.loop.period_s;
  j["cycles"] = out.stats.cycles;
  j["completed"] = out.completed();
  j["stop_reason"] = runtime::to_string(out.reason);
  j["supervisor"] = out.supervisor;
  j["plant_nonfinite_events"] = out.plant_nonfinite;
  j["robot_file"] = out.setup.robot_file;
  j["truth_file"] = out.setup.truth_file;
  j["truth"] = {{"mass_scale", out.setup.offsets.mass_scale},
                {"muscle_force_scale", {out.setup.truth.muscle_force_scale[0], out.setup.truth.muscle_force_scale[1],
                                        out.setup.truth.muscle_force_scale[2]}},
                {"valve_time_constant_scale", out.setup.truth.valve.time_constant_scale},
                {"com_offset_m", vec_json(out.setup.offsets.com_offset)},
                {"unmodelled_effects", out.setup.offsets.unmodelled_effects}};
  {
    // The plant's valves as they are (for `softankle identify`'s truth): the time constants with their scale, the
    // catalogue errors only when the plant has them, and each valve's seeded repeatability offset.
    const auto& pc = robot.plant().config().robot;
    const auto& v = pc.valve;
    const bool acc = pc.effects.valve_accuracy;
    nlohmann::json tv;
    for (std::size_t b = 0; b < v.table_pressure_pa.size(); ++b) {
      tv["table_pressure_bar"].push_back(v.table_pressure_pa[b] * 1e-5);
      tv["time_constant_s"].push_back(v.time_constant_s[b] * v.time_constant_scale);
      tv["dead_time_s"].push_back(v.dead_time_s[b]);
    }
    tv["pressure_at_min_bar"] = v.pressure_at_min_pa * 1e-5;
    tv["pressure_at_max_bar"] = v.pressure_at_max_pa * 1e-5;
    tv["linearity_fs"] = acc ? v.linearity_fs : 0.0;
    tv["hysteresis_fs"] = acc ? v.hysteresis_fs : 0.0;
    const auto& r = robot.plant().state().repeat_offset_fs;
    tv["repeat_offset_fs"] = acc ? nlohmann::json::array({r[0], r[1], r[2]}) : nlohmann::json::array({0.0, 0.0, 0.0});
    j["truth"]["valve"] = tv;
    // The platform's mass properties and the effects as the plant has them (a switched-off effect is zero), for
    // `softankle identify --model muscle|hysteresis|friction`'s truth.
    const auto& e = pc.effects;
    j["truth"]["body"] = {{"mass_kg", pc.body.mass_kg},
                          {"com_mm", {pc.body.com.x() * 1e3, pc.body.com.y() * 1e3, pc.body.com.z() * 1e3}}};
    j["truth"]["effects"] = {{"hysteresis_band", e.hysteresis_band},
                             {"hysteresis_width", e.hysteresis_width},
                             {"muscle_damping_ns_per_m", e.muscle_damping_ns_per_m},
                             {"pulley_mu", e.pulley_mu},
                             {"joint_coulomb_nm", {e.joint_coulomb[0], e.joint_coulomb[1]}},
                             {"joint_viscous_nms_per_rad", {e.joint_viscous[0], e.joint_viscous[1]}}};
    // The plant's static force law and every law's coefficients (identify's truth for the law's shape).
    const auto& mu = pc.muscle;
    j["truth"]["muscle"] = {
        {"model", model::to_string(mu.kind)},
        {"sarosi",
         {{"a", mu.sarosi.a}, {"b", mu.sarosi.b}, {"c", mu.sarosi.c}, {"d", mu.sarosi.d}, {"e", mu.sarosi.e},
          {"f", mu.sarosi.f}}},
        {"tondu_lopez", {{"r0_mm", mu.tondu.r0_m * 1e3}, {"alpha0_deg", rad2deg(mu.tondu.alpha0_rad)}, {"k", mu.tondu.k}}},
        {"chou_hannaford", {{"thread_length_mm", mu.chou.thread_length_m * 1e3}, {"turns", mu.chou.turns}}}};
  }
  if (out.setup.subject) {
    const auto& s = *out.setup.subject;
    j["subject"] = {{"id", s.id},
                    {"gender", s.gender},
                    {"age_years", s.age_years},
                    {"height_m", s.height_m},
                    {"weight_kg", s.weight_kg},
                    {"stiffness_nm_per_rad", vec_json(s.impedance.stiffness)},
                    {"damping_nms_per_rad", vec_json(s.impedance.damping)},
                    {"end_stiffness_nm_per_rad", vec_json(s.impedance.end_stiffness)},
                    {"ankle_offset_m", vec_json(s.ankle_offset)}};
    // The patient's effort and spasticity, when there are any (a relaxed patient's summary is as it always was).
    if (model::effort_active(s.effort)) {
      const auto& e = s.effort;
      j["subject"]["effort"] = {{"strength_fraction", e.strength_fraction},
                                {"healthy_peak_nm", vec_json(e.healthy_peak_nm)},
                                {"reaction_delay_s", e.reaction_delay_s},
                                {"stiffness_nm_per_rad", vec_json(e.stiffness_nm_per_rad)},
                                {"damping_nms_per_rad", vec_json(e.damping_nms_per_rad)},
                                {"motor_noise_fraction", e.motor_noise_fraction},
                                {"noise_bandwidth_hz", e.noise_bandwidth_hz},
                                {"follows_trajectory", closed_loop}};
    }
    if (model::spasticity_active(s.spasticity)) {
      j["subject"]["spasticity"] = {{"threshold_speed_rad_s", vec_json(s.spasticity.threshold_speed_rad_s)},
                                    {"gain_nms_per_rad", vec_json(s.spasticity.gain_nms_per_rad)}};
    }
  } else {
    j["subject"] = nullptr;
  }
  if (closed_loop) j["trajectory"] = out.trajectory;
  if (!out.adaptive_law.empty()) j["adaptive_law"] = out.adaptive_law;
  const auto active = out.active_rows();
  if (closed_loop) {
    const auto& m = out.metrics;
    j["evaluated_window_s"] = {m.from_s, m.to_s};
    j["metrics"] = m;
    j["metrics"]["samples"] = m.samples;
    if (req.keep_records) {
      std::size_t force_sat = 0, press_sat = 0, obs_bound = 0;
      for (const auto& r : active) {
        force_sat += (r.ctrl_flags & control::kFlagForceSaturated) != 0;
        press_sat += (r.ctrl_flags & control::kFlagPressureSaturated) != 0;
        obs_bound += (r.ctrl_flags & control::kFlagObserverBound) != 0;
      }
      j["flag_counts"] = {{"force_saturated", force_sat}, {"pressure_saturated", press_sat},
                          {"observer_bound", obs_bound}};
    }
  } else if (!active.empty()) {
    // Open loop: where the platform went.
    Vec2 lo = Vec2::Constant(1e9), hi = Vec2::Constant(-1e9);
    for (const auto& r : active) {
      const Vec2 q(r.q_true[0], r.q_true[1]);
      lo = lo.cwiseMin(q);
      hi = hi.cwiseMax(q);
    }
    const auto& last = active.back();
    j["final_angles_deg"] = {rad2deg(last.q_true[0]), rad2deg(last.q_true[1])};
    j["final_pressures_bar"] = {pa2bar(last.p_true[0]), pa2bar(last.p_true[1]), pa2bar(last.p_true[2])};
    j["angle_range_deg"] = {{"theta", {rad2deg(lo[0]), rad2deg(hi[0])}}, {"phi", {rad2deg(lo[1]), rad2deg(hi[1])}}};
  }
  out.summary_json = j.dump(2);

  if (!req.out_dir.empty()) {
    namespace fs = std::filesystem;
    out.log_path = (fs::path(req.out_dir) / "log.csv").string();
    out.summary_path = (fs::path(req.out_dir) / "summary.json").string();
    if (req.keep_records) {
      std::string why;
      if (!runtime::write_records_csv(out.log_path, out.rows, &why)) throw Error(why);
    }
    write_file(out.summary_path, out.summary_json + "\n");
  }
  return out;
}

}  // namespace softankle::experiment

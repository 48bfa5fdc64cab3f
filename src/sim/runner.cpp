#include "softankle/sim/runner.hpp"

#include <algorithm>
#include <array>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <memory>

#include "softankle/config/loader.hpp"
#include "softankle/model/dynamics.hpp"
#include "softankle/model/kinematics.hpp"
#include "softankle/model/valve.hpp"

namespace softankle::sim {

RunSetup prepare_run(const Scenario& scenario) {
  RunSetup s;
  s.scenario = scenario;
  s.robot_file = scenario.robot_file.empty() ? config::config_path("robot.yaml") : scenario.robot_file;
  const model::RobotParams loaded = config::load_robot(s.robot_file);
  s.nominal = make_nominal_robot(loaded);
  if (scenario.truth_file == "none") {
    s.truth_is_nominal = true;
    s.truth_file = "none";
    s.offsets = model::TruthOffsets{1.0, 1.0, 1.0, Vec3::Zero(), 0.0, false};
    s.truth = s.nominal;
  } else {
    s.truth_file = scenario.truth_file.empty() ? config::config_path("truth.yaml") : scenario.truth_file;
    s.offsets = config::load_truth(s.truth_file);
    s.truth = make_true_robot(loaded, s.offsets, scenario.seed);
  }
  if (scenario.subject_id) {
    s.subjects_file = config::config_path("subjects.yaml");
    const config::SubjectsConfig sc = config::load_subjects(s.subjects_file);
    for (const auto& sub : sc.subjects) {
      if (sub.id == *scenario.subject_id) {
        model::Subject chosen = sub;
        chosen.impedance = model::draw_impedance(sc.ranges, sub, scenario.seed);
        chosen.torque = scenario.subject_torque;
        s.subject = chosen;
      }
    }
    if (!s.subject) {
      throw config::ConfigError({{scenario.file, "subject.id", std::to_string(*scenario.subject_id),
                                  "a subject id listed in " + s.subjects_file}});
    }
  }
  return s;
}

void apply_scenario_events(const Scenario& sc, double t, double period, PlantState* ps) noexcept {
  ActuatorFaults& f = ps->faults;
  for (const auto& e : sc.actuator_faults) {
    if (!(t >= e.start_s && t < e.start_s + period)) continue;
    const auto m = static_cast<std::size_t>(std::clamp(e.muscle, 0, 2));
    switch (e.kind) {
      case ActuatorFaultEvent::Kind::kSupplyLoss: f.supply_scale = e.value; break;
      case ActuatorFaultEvent::Kind::kLeak: f.leak_per_s[m] = e.value; break;
      case ActuatorFaultEvent::Kind::kBurst: f.burst[m] = true; break;
      case ActuatorFaultEvent::Kind::kValveStuck: f.valve_stuck[m] = true; break;
    }
  }
  ExternalForce& ext = ps->external;
  ext.force_fixed.setZero();
  for (const auto& w : sc.resistance) {
    if (t >= w.start_s && t < w.start_s + w.duration_s) {
      ext.point_moving = w.point_m;
      ext.force_fixed += w.force_n;
    }
  }
}

RunResult run(const RunSetup& setup, control::Controller* controller, const ReferenceFn& reference,
              const std::function<void(double)>& progress) {
  const Scenario& sc = setup.scenario;
  PlantConfig pc;
  pc.robot = setup.truth;
  pc.subject = setup.subject;
  pc.seed = sc.seed;
  pc.sensor_noise = sc.sensor_noise;
  Plant plant(pc);
  plant.reset(sc.initial_pose_rad, sc.pretension_n);
  for (const auto& f : sc.sensor_faults) plant.mutable_state().sensors.add_fault(f);

  const double period = setup.truth.integrator.control_period_s;
  const auto n = static_cast<std::size_t>(std::llround(sc.duration_s / period));
  RunResult res;
  res.controller = controller ? controller->name() : "";
  res.evaluate_from_s = sc.evaluate_from_s;
  res.evaluate_to_s = sc.duration_s;
  res.rows.reserve(n);
  const Vec3 l_home = model::home_lengths(setup.nominal.geometry);

  Measurements meas;
  plant.measure(&meas);
  if (controller) controller->reset(meas);
  std::size_t next_progress = 0;
  for (std::size_t k = 0; k < n; ++k) {
    const double t = static_cast<double>(k) * period;
    LogRow& row = res.rows.emplace_back();  // filled in place (reserved above: no reallocation)
    row.t_s = t;
    if (controller) {
      const control::Reference ref = reference ? reference(t) : control::Reference{};
      row.q_desired = ref.q;
      row.x_desired = l_home - model::wire_lengths(setup.nominal.geometry, ref.q);
      controller->step(meas, ref, period, &row.control);
    } else {
      const OpenLoop& ol = *sc.open_loop;
      for (int i = 0; i < 3; ++i) {
        const double v = ol.muscles[static_cast<std::size_t>(i)].at(t);
        row.control.command.voltage_v[i] =
            ol.pressure_mode ? model::valve_voltage_from_pressure(setup.truth.valve, bar2pa(v)) : v;
        row.control.pressure_cmd_pa[i] = model::valve_pressure_from_voltage(setup.truth.valve,
                                                                            row.control.command.voltage_v[i]);
      }
    }
    row.q_measured = meas.angles_rad;
    row.x_measured = meas.actuator_m;
    row.q_true = plant.state().x.q;
    row.pressure_pa = plant.state().x.pressure_pa;
    row.muscle_force_n = plant.state().muscle_force_n;
    row.human_torque = plant.state().human_torque;

    PlantState& ps = plant.mutable_state();
    apply_scenario_events(sc, t, period, &ps);
    row.external_force_n = ps.external.force_fixed.norm();
    row.external_torque = ps.external.force_fixed.squaredNorm() > 0.0
                              ? model::point_force_torque(ps.x.q, ps.external.point_moving, ps.external.force_fixed)
                              : Vec2::Zero();

    plant.step(row.control.command);
    plant.measure(&meas);
    const auto& q = plant.state().x.q;
    if (!(std::abs(q[0]) < 1.2 && std::abs(q[1]) < 1.2)) {
      res.aborted = true;
      res.abort_reason = "the platform left +-70 deg at t = " + std::to_string(t) + " s";
      break;
    }
    if (progress && k >= next_progress) {
      progress(static_cast<double>(k) / static_cast<double>(n));
      next_progress += static_cast<std::size_t>(1.0 / period);
    }
  }
  res.plant_nonfinite = plant.state().health_nonfinite;
  if (progress) progress(1.0);
  return res;
}

bool write_log_csv(const RunResult& result, const std::string& path) {
  std::FILE* f = std::fopen(path.c_str(), "w");
  if (f == nullptr) return false;
  std::fputs(
      "t_s,theta_d_deg,phi_d_deg,theta_deg,phi_deg,theta_true_deg,phi_true_deg,"
      "x1_d_mm,x2_d_mm,x3_d_mm,x1_mm,x2_mm,x3_mm,e_theta_deg,e_phi_deg,"
      "s_theta_rad_s,s_phi_rad_s,tau_theta_Nm,tau_phi_Nm,tau_ach_theta_Nm,tau_ach_phi_Nm,"
      "tau_d_hat_theta_Nm,tau_d_hat_phi_Nm,beta_hat_theta,beta_hat_phi,"
      "F1_cmd_N,F2_cmd_N,F3_cmd_N,p1_cmd_bar,p2_cmd_bar,p3_cmd_bar,p1_bar,p2_bar,p3_bar,"
      "u1_V,u2_V,u3_V,F1_N,F2_N,F3_N,tau_human_theta_Nm,tau_human_phi_Nm,"
      "tau_ext_theta_Nm,tau_ext_phi_Nm,f_ext_N,flags\n",
      f);
  // std::to_chars gives exactly printf's digits (%.Nf for fixed, %.Ng for general) several times faster; a row is
  // built in a buffer and written at once. (A 42-s run's 42 000 rows: 46 values each.)
  constexpr auto kFixed = std::chars_format::fixed;
  constexpr auto kGeneral = std::chars_format::general;
  std::array<char, 2048> line{};
  for (const auto& r : result.rows) {
    const auto& c = r.control;
    char* p = line.data();
    char* const end = line.data() + line.size();
    auto put = [&](double v, std::chars_format fmt, int precision) {
      p = std::to_chars(p, end, v, fmt, precision).ptr;
      *p++ = ',';
    };
    put(r.t_s, kFixed, 4);
    for (int j = 0; j < 2; ++j) put(rad2deg(r.q_desired[j]), kFixed, 5);
    for (int j = 0; j < 2; ++j) put(rad2deg(r.q_measured[j]), kFixed, 5);
    for (int j = 0; j < 2; ++j) put(rad2deg(r.q_true[j]), kFixed, 5);
    for (int j = 0; j < 3; ++j) put(r.x_desired[j] * 1e3, kFixed, 4);
    for (int j = 0; j < 3; ++j) put(r.x_measured[j] * 1e3, kFixed, 4);
    for (int j = 0; j < 2; ++j) put(rad2deg(r.q_measured[j] - r.q_desired[j]), kFixed, 5);
    for (int j = 0; j < 2; ++j) put(c.s[j], kGeneral, 6);
    for (int j = 0; j < 2; ++j) put(c.tau[j], kGeneral, 6);
    for (int j = 0; j < 2; ++j) put(c.tau_achieved[j], kGeneral, 6);
    for (int j = 0; j < 2; ++j) put(c.tau_d_hat[j], kGeneral, 6);
    for (int j = 0; j < 2; ++j) put(c.beta_hat[j], kGeneral, 6);
    for (int j = 0; j < 3; ++j) put(c.force_n[j], kFixed, 3);
    for (int j = 0; j < 3; ++j) put(pa2bar(c.pressure_cmd_pa[j]), kFixed, 5);
    for (int j = 0; j < 3; ++j) put(pa2bar(r.pressure_pa[j]), kFixed, 5);
    for (int j = 0; j < 3; ++j) put(c.command.voltage_v[j], kFixed, 5);
    for (int j = 0; j < 3; ++j) put(r.muscle_force_n[j], kFixed, 3);
    for (int j = 0; j < 2; ++j) put(r.human_torque[j], kGeneral, 6);
    for (int j = 0; j < 2; ++j) put(r.external_torque[j], kGeneral, 6);
    put(r.external_force_n, kGeneral, 4);
    p = std::to_chars(p, end, c.flags).ptr;
    *p++ = '\n';
    std::fwrite(line.data(), 1, static_cast<std::size_t>(p - line.data()), f);
  }
  const bool ok = std::ferror(f) == 0;
  return std::fclose(f) == 0 && ok;
}

}  // namespace softankle::sim

#include <algorithm>

#include "softankle/core/error.hpp"
#include "softankle/core/fastmath.hpp"
#include "softankle/model/kinematics.hpp"

#include "softankle/sim/scenario.hpp"

namespace softankle::sim {

double Profile::at(double t) const noexcept {
  switch (kind) {
    case Kind::kConstant: return value;
    case Kind::kSteps: {
      double v = value;
      for (std::size_t i = 0; i < times_s.size(); ++i) {
        if (t >= times_s[i]) v = values[i];
      }
      return v;
    }
    case Kind::kRamp: {
      if (t <= start_s) return from;
      if (t >= end_s) return to;
      return from + (to - from) * (t - start_s) / (end_s - start_s);
    }
    case Kind::kSine: return offset + amplitude * sin_inline(2.0 * kPi * frequency_hz * t + phase_rad);
    case Kind::kChirp: {
      if (t <= start_s || t >= end_s) return offset;
      // phase 2 pi (f0 tau + (f1 - f0) tau^2 / (2 T)), tau = t - start_s: the frequency goes from f0 to f1 linearly
      const double tau = t - start_s, T = end_s - start_s;
      const double cycles = frequency_hz * tau + 0.5 * (to_frequency_hz - frequency_hz) * tau * tau / T;
      return offset + amplitude * sin_inline(2.0 * kPi * cycles);
    }
    case Kind::kSamples: {
      if (times_s.empty()) return 0.0;
      if (t <= times_s.front()) return values.front();
      if (t >= times_s.back()) return values.back();
      const auto it = std::upper_bound(times_s.begin(), times_s.end(), t);
      const std::size_t i = static_cast<std::size_t>(it - times_s.begin());
      const double a = (t - times_s[i - 1]) / (times_s[i] - times_s[i - 1]);
      return values[i - 1] + a * (values[i] - values[i - 1]);
    }
  }
  return 0.0;
}


std::vector<double> cycle_onsets_s(const CycleResistance& r, const control::Trajectory& tr) {
  std::vector<double> t;
  const double period = tr.period_s();
  for (std::size_t k = 0; k < r.phases.size(); ++k) {
    t.push_back(tr.approach_s() + (static_cast<double>(k) + r.onset_phase_deg / 360.0) * period);
  }
  return t;
}

std::vector<ResistanceWindow> expand_cycle_resistance(const CycleResistance& r, const control::Trajectory& tr) {
  const double period = tr.period_s();
  if (!(period > 0.0)) {
    throw Error(Problem{"", "resistance_cycles", "", "a periodic trajectory (sine family)", 0,
                        "forces per cycle need a trajectory with a period"});
  }
  const std::vector<double> onsets = cycle_onsets_s(r, tr);
  auto point_z = [&](double t) { return (model::rotation(tr.evaluate(t).q) * r.point_m)[2]; };
  std::vector<ResistanceWindow> w;
  for (std::size_t k = 0; k < r.phases.size(); ++k) {
    const CycleResistance::Phase& ph = r.phases[k];
    if (!(ph.duration_s < period)) {
      throw Error(Problem{"", "resistance_cycles.phases[" + std::to_string(k) + "].duration_s",
                          std::to_string(ph.duration_s), "shorter than one cycle (" + std::to_string(period) + " s)"});
    }
    if (!(ph.force_n > 0.0 && ph.duration_s > 0.0)) continue;
    ResistanceWindow win;
    win.start_s = onsets[k];
    win.duration_s = ph.duration_s;
    win.point_m = r.point_m;
    // The point's desired motion over the window (at most half a cycle, so that it does not reverse).
    const double span = std::min(ph.duration_s, 0.5 * period);
    const double dz = point_z(win.start_s + span) - point_z(win.start_s);
    win.force_n = Vec3(0.0, 0.0, dz > 0.0 ? -ph.force_n : ph.force_n);
    w.push_back(win);
  }
  return w;
}

bool EffortOverride::any() const noexcept {
  return strength_fraction || healthy_peak_nm || reaction_delay_s || stiffness_nm_per_rad || damping_nms_per_rad ||
         motor_noise_fraction || noise_bandwidth_hz;
}

void EffortOverride::apply(model::VoluntaryEffort* e) const noexcept {
  if (strength_fraction) e->strength_fraction = *strength_fraction;
  if (healthy_peak_nm) e->healthy_peak_nm = *healthy_peak_nm;
  if (reaction_delay_s) e->reaction_delay_s = *reaction_delay_s;
  if (stiffness_nm_per_rad) e->stiffness_nm_per_rad = *stiffness_nm_per_rad;
  if (damping_nms_per_rad) e->damping_nms_per_rad = *damping_nms_per_rad;
  if (motor_noise_fraction) e->motor_noise_fraction = *motor_noise_fraction;
  if (noise_bandwidth_hz) e->noise_bandwidth_hz = *noise_bandwidth_hz;
}

bool SpasticityOverride::any() const noexcept { return threshold_speed_rad_s || gain_nms_per_rad; }

void SpasticityOverride::apply(model::Spasticity* s) const noexcept {
  if (threshold_speed_rad_s) s->threshold_speed_rad_s = *threshold_speed_rad_s;
  if (gain_nms_per_rad) s->gain_nms_per_rad = *gain_nms_per_rad;
}

ExternalForce external_force_at(const Scenario& sc, double t, const ExternalForce& none) noexcept {
  ExternalForce ext = none;
  ext.force_fixed.setZero();
  for (const auto& w : sc.resistance) {
    if (t >= w.start_s && t < w.start_s + w.duration_s) {
      ext.point_moving = w.point_m;
      ext.force_fixed += w.force_n;
    }
  }
  return ext;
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
  ps->external = external_force_at(sc, t, ps->external);
}

}  // namespace softankle::sim

#include "softankle/config/loader.hpp"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "patient_keys.hpp"
#include "softankle/core/input_file.hpp"
#include "yaml_reader.hpp"
#include "softankle/core/fastmath.hpp"

namespace softankle::config {

using sim::ActuatorFaultEvent;
using sim::OpenLoop;
using sim::Profile;
using sim::ResistanceWindow;
using sim::Scenario;

namespace {

std::string resolve_path(const std::string& scenario_file, const std::string& p) {
  namespace fs = std::filesystem;
  if (p.empty() || fs::path(p).is_absolute()) return p;
  const fs::path rel = fs::path(scenario_file).parent_path() / p;
  if (fs::exists(rel)) return rel.string();
  return p;
}

// Reads a two-column CSV (time, value) with a header line; problems go to the reader.
void load_samples_csv(YamlReader& r, const Node& at, const std::string& key, const std::string& path,
                      Profile* out) {
  std::string text;
  InputFileError error;
  if (!read_input_file(path, "CSV", kMaxCsvFileBytes, &text, &error)) {
    r.problem(at, key, error.expected + " (" + path + " " + error.what + ")");
    return;
  }
  if (const std::size_t bad = invalid_utf8_offset(text); bad != std::string::npos) {
    r.problem(at, key, "a file of UTF-8 text (" + path + ": " + describe_invalid_utf8(text, bad) + ")");
    return;
  }
  std::istringstream in(text);
  std::string line;
  std::getline(in, line);  // header
  int row = 1;
  double last_t = -INFINITY;
  while (std::getline(in, line)) {
    ++row;
    if (line.empty()) continue;
    std::stringstream ss(line);
    std::string a, b;
    std::getline(ss, a, ',');
    std::getline(ss, b, ',');
    char* end_a = nullptr;
    char* end_b = nullptr;
    const double t = std::strtod(a.c_str(), &end_a);
    const double v = std::strtod(b.c_str(), &end_b);
    if (a.empty() || b.empty() || *end_a != '\0' || *end_b != '\0' || !std::isfinite(t) || !std::isfinite(v)) {
      r.problem(at, key, "rows of two numbers 't_s,value' (" + path + " row " + std::to_string(row) + ": '" + line +
                             "')");
      return;
    }
    if (!(t > last_t)) {
      r.problem(at, key, "strictly increasing times (" + path + " row " + std::to_string(row) + ")");
      return;
    }
    last_t = t;
    out->times_s.push_back(t);
    out->values.push_back(v);
  }
  if (out->times_s.empty()) r.problem(at, key, "at least one data row in " + path);
}

Profile read_profile(YamlReader& r, const Node& n, const config::Range& range, const std::string& scenario_file) {
  Profile p;
  const std::string kind = r.choice(n, "kind", {"constant", "steps", "ramp", "sine", "csv", "prbs", "chirp", "triangle"});
  if (kind == "constant") {
    p.kind = Profile::Kind::kConstant;
    p.value = r.number(n, "value", range);
  } else if (kind == "steps") {
    p.kind = Profile::Kind::kSteps;
    p.value = r.number(n, "initial", range);
    for (const Node& s : r.list(n, "steps", 1, 1000)) {
      p.times_s.push_back(r.number(s, "t_s", config::non_negative()));
      p.values.push_back(r.number(s, "value", range));
    }
    for (std::size_t i = 1; i < p.times_s.size(); ++i) {
      if (!(p.times_s[i] > p.times_s[i - 1])) {
        r.problem(n, "steps", "step times in strictly increasing order");
        break;
      }
    }
  } else if (kind == "ramp") {
    p.kind = Profile::Kind::kRamp;
    p.start_s = r.number(n, "start_s", config::non_negative());
    p.end_s = r.number(n, "end_s", config::non_negative());
    p.from = r.number(n, "from", range);
    p.to = r.number(n, "to", range);
    if (!(p.end_s > p.start_s)) r.problem(n, "end_s", "a time after start_s");
  } else if (kind == "sine") {
    p.kind = Profile::Kind::kSine;
    p.offset = r.number(n, "offset", range);
    p.amplitude = r.number(n, "amplitude", config::non_negative());
    p.frequency_hz = r.number(n, "frequency_hz", config::closed(0.0, 100.0));
    p.phase_rad = deg2rad(r.number_or(n, "phase_deg", config::closed(-360.0, 360.0), 0.0));
    if (!(range.contains(p.offset - p.amplitude) && range.contains(p.offset + p.amplitude))) {
      r.problem(n, "amplitude", "offset +- amplitude within " + range.describe());
    }
  } else if (kind == "prbs") {
    // A maximum-length pseudo-random binary sequence (a 9-bit linear feedback shift register, x^9 + x^5 + 1, period
    // 511 bits): `low` or `high` for each bit of bit_s from start_s to end_s, `initial` before and after. Its
    // spectrum is flat up to about 0.44 / bit_s; `seed` (1 to 511) is the register's first state.
    p.kind = Profile::Kind::kSteps;
    const double low = r.number(n, "low", range), high = r.number(n, "high", range);
    p.value = r.number(n, "initial", range);
    const double start = r.number(n, "start_s", config::non_negative());
    const double end = r.number(n, "end_s", config::non_negative());
    const double bit = r.number(n, "bit_s", config::closed(0.001, 60.0));
    auto reg = static_cast<unsigned>(r.integer_or(n, "seed", 1, 511, 1));
    if (!(high > low)) r.problem(n, "high", "a value above low");
    if (!(end > start)) r.problem(n, "end_s", "a time after start_s");
    if (end > start && (end - start) / bit > 100000.0) r.problem(n, "bit_s", "at most 100000 bits from start_s to end_s");
    if (high > low && end > start && bit > 0.0 && (end - start) / bit <= 100000.0) {
      for (double t = start; t < end - 1e-12; t += bit) {
        const unsigned b = ((reg >> 8) ^ (reg >> 4)) & 1u;  // taps 9 and 5
        reg = ((reg << 1) | b) & 0x1FFu;
        p.times_s.push_back(t);
        p.values.push_back((reg & 1u) != 0 ? high : low);
      }
      p.times_s.push_back(end);
      p.values.push_back(p.value);
    }
  } else if (kind == "chirp") {
    p.kind = Profile::Kind::kChirp;
    p.offset = r.number(n, "offset", range);
    p.amplitude = r.number(n, "amplitude", config::non_negative());
    p.start_s = r.number(n, "start_s", config::non_negative());
    p.end_s = r.number(n, "end_s", config::non_negative());
    p.frequency_hz = r.number(n, "from_hz", config::closed(0.0, 100.0));
    p.to_frequency_hz = r.number(n, "to_hz", config::closed(0.0, 100.0));
    if (!(p.end_s > p.start_s)) r.problem(n, "end_s", "a time after start_s");
    if (!(range.contains(p.offset - p.amplitude) && range.contains(p.offset + p.amplitude))) {
      r.problem(n, "amplitude", "offset +- amplitude within " + range.describe());
    }
  } else if (kind == "triangle") {
    // From `base`, a ramp up to each of `peaks` and back, each ramp ramp_s long, from start_s: the largest peak
    // traces the major loop of a hysteresis, the smaller ones minor loops. Linear between the vertices.
    p.kind = Profile::Kind::kSamples;
    const double base = r.number(n, "base", range);
    double t = r.number(n, "start_s", config::non_negative());
    const double ramp = r.number(n, "ramp_s", config::closed(0.01, 600.0));
    p.times_s.push_back(t);
    p.values.push_back(base);
    for (const Node& k : r.list(n, "peaks", 1, 100)) {
      const double peak = r.number(k, "", range);
      p.times_s.push_back(t += ramp);
      p.values.push_back(peak);
      p.times_s.push_back(t += ramp);
      p.values.push_back(base);
    }
  } else if (kind == "csv") {
    p.kind = Profile::Kind::kSamples;
    const std::string file = resolve_path(scenario_file, r.text(n, "file"));
    if (!file.empty()) load_samples_csv(r, n, "file", file, &p);
    for (double v : p.values) {
      if (!range.contains(v)) {
        r.problem(n, "file", "values within " + range.describe() + " (found " + config::format_number(v) + ")");
        break;
      }
    }
  }
  return p;
}


// The `trajectory:` section: its kind by its one name (control::parse_trajectory_kind), then that kind's keys, angles
// in degrees, into its parameter struct in SI units.
control::TrajectorySpec read_trajectory(YamlReader& r, const Node& tr, const std::string& path) {
  using namespace control;
  TrajectorySpec t;
  const std::string name = r.choice(tr, "kind", trajectory_kind_names());
  TrajectoryKind kind = TrajectoryKind::kSine;
  parse_trajectory_kind(name, &kind);
  const Range ang = closed(-45.0, 45.0);
  const Range amp = closed(0.0, 45.0);
  const Range freq = left_open(0.0, 5.0);
  const double d2r = kPi / 180.0;
  auto deg2 = [&](const std::string& key, const Vec2& fallback_deg) -> Vec2 {
    Vec2 v = fallback_deg;
    if (r.has(tr, key)) v = r.vec2(tr, key, ang);
    return v * d2r;
  };
  auto deg1 = [&](const std::string& key, const Range& range, double fallback_deg) {
    return r.number_or(tr, key, range, fallback_deg) * d2r;
  };
  switch (kind) {
    case TrajectoryKind::kHold: {
      HoldParams p;
      p.q_rad = r.vec2(tr, "pose_deg", ang) * d2r;
      t.params = p;
      break;
    }
    case TrajectoryKind::kStep: {
      StepParams p;
      p.q0_rad = r.vec2(tr, "from_deg", ang) * d2r;
      p.q1_rad = r.vec2(tr, "to_deg", ang) * d2r;
      p.t_step_s = r.number(tr, "step_time_s", non_negative());
      t.params = p;
      break;
    }
    case TrajectoryKind::kSine: {
      SineParams p;
      p.amplitude_rad = r.vec2(tr, "amplitude_deg", amp) * d2r;
      p.frequency_hz = Vec2::Constant(r.number(tr, "frequency_hz", freq));
      Vec2 phase_deg(0.0, 90.0);
      if (r.has(tr, "phase_deg")) phase_deg = r.vec2(tr, "phase_deg", closed(-360.0, 360.0));
      p.phase_rad = phase_deg * d2r;
      p.offset_rad = deg2("offset_deg", Vec2::Zero());
      t.params = p;
      break;
    }
    case TrajectoryKind::kPaperSine:
    case TrajectoryKind::kDisturbanceSine: {
      PaperSineParams p;
      p.amplitude_rad = r.number(tr, "amplitude_deg", amp) * d2r;
      p.frequency_hz = r.number(tr, "frequency_hz", freq);
      if (kind == TrajectoryKind::kPaperSine) {
        t.params = p;
      } else {
        t.params = DisturbanceSineParams{p};
      }
      break;
    }
    case TrajectoryKind::kDorsiPlantarflexion:
    case TrajectoryKind::kInversionEversion: {
      AxisExerciseParams p;
      p.amplitude_rad = r.number(tr, "amplitude_deg", amp) * d2r;
      p.frequency_hz = r.number(tr, "frequency_hz", freq);
      p.centre_rad = deg1("centre_deg", ang, 0.0);
      p.other_axis_rad = deg1("other_axis_deg", ang, 0.0);
      p.phase_rad = deg1("phase_deg", closed(-360.0, 360.0), 0.0);
      if (kind == TrajectoryKind::kDorsiPlantarflexion) {
        t.params = DorsiPlantarflexionParams{p};
      } else {
        t.params = InversionEversionParams{p};
      }
      break;
    }
    case TrajectoryKind::kCircumduction: {
      CircumductionParams p;
      p.radius_rad = r.vec2(tr, "radius_deg", amp) * d2r;
      p.centre_rad = deg2("centre_deg", Vec2::Zero());
      p.frequency_hz = r.number(tr, "frequency_hz", freq);
      p.phase_rad = deg1("phase_deg", closed(-360.0, 360.0), 0.0);
      p.reverse = r.flag_or(tr, "reverse", false);
      t.params = p;
      break;
    }
    case TrajectoryKind::kSampled: {
      SampledParams p;
      p.file = resolve_path(path, r.text(tr, "file"));
      if (r.has(tr, "interpolation")) {
        const std::string i = r.choice(tr, "interpolation", {"cubic-hermite", "linear"});
        p.interpolation = i == "linear" ? Interpolation::kLinear : Interpolation::kCubicHermite;
      }
      t.params = p;
      break;
    }
  }
  const bool at_rest = kind == TrajectoryKind::kStep || kind == TrajectoryKind::kHold;
  t.approach_s = r.number_or(tr, "approach_s", closed(0.0, 30.0), at_rest ? 0.0 : 2.0);
  return t;
}

}  // namespace

namespace {
sim::Scenario read_scenario(YamlReader& r, const Overrides& overrides) {
  r.apply_overrides(overrides);
  const std::string& path = r.file();
  Scenario s;
  s.file = path;
  if (!r.loaded()) r.throw_if_problems();
  const Node root = r.root();
  s.name = r.text(root, "name");
  s.description = r.has(root, "description") ? r.text(root, "description") : "";
  s.duration_s = r.number(root, "duration_s", config::left_open(0.0, 3600.0));
  s.seed = static_cast<std::uint64_t>(r.integer_or(root, "seed", 0, 2147483647, 1));
  if (r.has(root, "robot")) s.robot_file = resolve_path(path, r.text(root, "robot"));
  if (r.has(root, "truth")) {
    const std::string t = r.text(root, "truth");
    s.truth_file = (t == "none") ? t : resolve_path(path, t);
  }
  if (r.has(root, "subject")) {
    const Node sub = r.map(root, "subject");
    s.subject_id = r.integer(sub, "id", 1, 5);
    if (r.has(sub, "torque")) {
      const Node tq = r.map(sub, "torque");
      const std::string kind = r.choice(tq, "kind", {"none", "constant", "spasm", "tremor"});
      auto& tp = s.subject_torque;
      tp.kind = kind == "constant" ? model::TorqueProfileKind::kConstant
                : kind == "spasm"  ? model::TorqueProfileKind::kSpasm
                : kind == "tremor" ? model::TorqueProfileKind::kTremor
                                   : model::TorqueProfileKind::kNone;
      if (tp.kind != model::TorqueProfileKind::kNone) {
        tp.amplitude_nm = r.vec2(tq, "amplitude_nm", config::closed(-60.0, 60.0));
        tp.start_s = r.number(tq, "start_s", config::non_negative());
        tp.duration_s = r.number_or(tq, "duration_s", config::closed(-1.0, 3600.0), -1.0);
        if (tp.kind == model::TorqueProfileKind::kTremor) {
          tp.frequency_hz = r.number(tq, "frequency_hz", config::closed(0.1, 30.0));
        }
      }
    }
  }
  // The subject's effort and spasticity as this scenario wants them (any subset of the keys of config/subjects.yaml's
  // effort: and spasticity:); there must be a subject to change.
  for (const char* key : {"subject_effort", "subject_spasticity"}) {
    if (!r.has(root, key)) continue;
    const Node n = r.map(root, key);
    if (key == std::string("subject_effort")) {
      read_effort(r, n, KeyPresence::kOptional, &s.subject_effort);
    } else {
      read_spasticity(r, n, KeyPresence::kOptional, &s.subject_spasticity);
    }
    if (!s.subject_id) {
      r.problem(root, key,
                "a scenario with a subject (subject: {id: 1..5}); without one there is no patient to change");
    }
  }
  if (r.has(root, "initial_pose_deg")) {
    s.initial_pose_rad = r.vec2(root, "initial_pose_deg", config::closed(-30.0, 30.0)) * (kPi / 180.0);
  }
  s.pretension_n = r.number_or(root, "pretension_n", config::closed(0.0, 500.0), 60.0);
  s.sensor_noise = r.flag_or(root, "sensor_noise", true);
  s.evaluate_from_s = r.number_or(root, "evaluate_from_s", config::non_negative(), 0.0);
  s.controller = r.has(root, "controller") ? r.text(root, "controller") : "";

  const bool has_open = r.has(root, "open_loop");
  const bool has_traj = r.has(root, "trajectory");
  if (has_open == has_traj) {
    r.problem(root, has_open ? "trajectory" : "open_loop",
              "exactly one of 'open_loop' (valve profiles) or 'trajectory' (closed loop)");
  }
  if (has_open) {
    const Node ol = r.map(root, "open_loop");
    OpenLoop o;
    const std::string mode = r.choice(ol, "mode", {"voltage", "pressure"});
    o.pressure_mode = mode == "pressure";
    const config::Range range = o.pressure_mode ? config::closed(0.0, 9.0) : config::closed(0.0, 5.0);
    const auto muscles = r.list(ol, "muscles", 3, 3);
    for (std::size_t i = 0; i < muscles.size() && i < 3; ++i) o.muscles[i] = read_profile(r, muscles[i], range, path);
    s.open_loop = o;
  }
  if (has_traj) s.trajectory = read_trajectory(r, r.map(root, "trajectory"), path);
  if (r.has(root, "resistance")) {
    for (const Node& w : r.list(root, "resistance", 0, 1000)) {
      ResistanceWindow rw;
      rw.start_s = r.number(w, "start_s", config::non_negative());
      rw.duration_s = r.number(w, "duration_s", config::positive());
      rw.force_n = r.vec3(w, "force_n", config::closed(-500.0, 500.0));
      if (r.has(w, "point_m")) rw.point_m = r.vec3(w, "point_m", config::closed(-0.5, 0.5));
      s.resistance.push_back(rw);
    }
  }
  if (r.has(root, "resistance_cycles")) {
    const Node rc = r.map(root, "resistance_cycles");
    sim::CycleResistance c;
    c.onset_phase_deg = r.number_or(rc, "onset_phase_deg", config::right_open(0.0, 360.0), 0.0);
    if (r.has(rc, "point_m")) c.point_m = r.vec3(rc, "point_m", config::closed(-0.5, 0.5));
    for (const Node& ph : r.list(rc, "phases", 1, 100)) {
      sim::CycleResistance::Phase p;
      p.force_n = r.number(ph, "force_n", config::closed(0.0, 200.0));
      p.duration_s = r.number_or(ph, "duration_s", config::non_negative(), 0.0);
      c.phases.push_back(p);
    }
    s.cycle_resistance = c;
  }
  if (r.has(root, "sensor_faults")) {
    for (const Node& f : r.list(root, "sensor_faults", 0, sim::SensorState::kMaxFaults)) {
      sim::SensorFault sf;
      const std::string ch = r.choice(f, "channel",
                                      {"theta", "phi", "actuator1", "actuator2", "actuator3", "pressure1", "pressure2",
                                       "pressure3", "force_x", "force_y", "force_z", "torque_x", "torque_y",
                                       "torque_z", "supply"});
      const std::string kind = r.choice(f, "kind", {"dropout", "stuck", "nan", "+inf", "-inf", "spike", "drift"});
      sim::parse_channel(ch, &sf.channel);
      sim::parse_fault_kind(kind, &sf.kind);
      sf.start_s = r.number(f, "start_s", config::non_negative());
      sf.duration_s = r.number_or(f, "duration_s", config::closed(-1.0, 3600.0), -1.0);
      sf.magnitude = r.number_or(f, "magnitude", config::any_finite(), 0.0);
      s.sensor_faults.push_back(sf);
    }
  }
  if (r.has(root, "actuator_faults")) {
    for (const Node& f : r.list(root, "actuator_faults", 0, 64)) {
      ActuatorFaultEvent e;
      const std::string kind = r.choice(f, "kind", {"supply-loss", "leak", "burst", "valve-stuck"});
      e.kind = kind == "supply-loss" ? ActuatorFaultEvent::Kind::kSupplyLoss
               : kind == "leak"      ? ActuatorFaultEvent::Kind::kLeak
               : kind == "burst"     ? ActuatorFaultEvent::Kind::kBurst
                                     : ActuatorFaultEvent::Kind::kValveStuck;
      e.start_s = r.number(f, "start_s", config::non_negative());
      if (e.kind != ActuatorFaultEvent::Kind::kSupplyLoss) e.muscle = r.integer(f, "muscle", 1, 3) - 1;
      if (e.kind == ActuatorFaultEvent::Kind::kSupplyLoss) {
        e.value = r.number_or(f, "remaining_fraction", config::closed(0.0, 1.0), 0.0);
      }
      if (e.kind == ActuatorFaultEvent::Kind::kLeak) e.value = r.number(f, "rate_per_s", config::closed(0.0, 1000.0));
      s.actuator_faults.push_back(e);
    }
  }
  if (s.trajectory && !(s.evaluate_from_s >= 0.0)) s.evaluate_from_s = 0.0;
  if (s.trajectory && !r.has(root, "evaluate_from_s")) s.evaluate_from_s = s.trajectory->approach_s;
  if (s.evaluate_from_s >= s.duration_s && s.duration_s > 0.0) {
    r.problem(root, "evaluate_from_s", "a time before duration_s (" + config::format_number(s.duration_s) + ")");
  }
  r.throw_if_problems();
  return s;
}
}  // namespace

sim::Scenario load_scenario(const std::string& path, const Overrides& overrides) {
  YamlReader r(path);
  return read_scenario(r, overrides);
}

sim::Scenario load_scenario_text(const std::string& text, const std::string& name, const Overrides& overrides) {
  YamlReader r = YamlReader::from_text(text, name);
  return read_scenario(r, overrides);
}

}  // namespace softankle::config

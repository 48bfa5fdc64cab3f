#include "softankle/sim/scenario.hpp"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "../config/input_file.hpp"
#include "../config/yaml_reader.hpp"
#include "softankle/core/fastmath.hpp"

namespace softankle::sim {

using config::Node;
using config::YamlReader;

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
  config::InputFileError error;
  if (!config::read_input_file(path, "CSV", config::kMaxCsvFileBytes, &text, &error)) {
    r.problem(at, key, error.expected + " (" + path + " " + error.what + ")");
    return;
  }
  if (const std::size_t bad = config::invalid_utf8_offset(text); bad != std::string::npos) {
    r.problem(at, key, "a file of UTF-8 text (" + path + ": " + config::describe_invalid_utf8(text, bad) + ")");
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
  const std::string kind = r.choice(n, "kind", {"constant", "steps", "ramp", "sine", "csv"});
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

}  // namespace

Scenario load_scenario(const std::string& path) {
  YamlReader r(path);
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
  if (has_traj) {
    const Node tr = r.map(root, "trajectory");
    TrajectorySpec t;
    t.kind = r.choice(tr, "kind",
                      {"hold", "step", "sine", "disturbance-sine", "dorsiflexion", "inversion", "circumduction", "csv"});
    const config::Range ang = config::closed(-45.0, 45.0);
    if (t.kind == "sine" || t.kind == "disturbance-sine" || t.kind == "dorsiflexion" || t.kind == "inversion" ||
        t.kind == "circumduction") {
      t.frequency_hz = r.number(tr, "frequency_hz", config::left_open(0.0, 5.0));
      if (t.kind == "sine" || t.kind == "circumduction") {
        t.amplitude_deg = r.vec2(tr, "amplitude_deg", config::closed(0.0, 45.0));
      } else {
        const double a = r.number(tr, "amplitude_deg", config::closed(0.0, 45.0));
        t.amplitude_deg = Vec2(a, a);
      }
      if (r.has(tr, "offset_deg")) t.offset_deg = r.vec2(tr, "offset_deg", ang);
    }
    if (t.kind == "hold") t.start_deg = r.vec2(tr, "pose_deg", ang);
    if (t.kind == "step") {
      t.start_deg = r.vec2(tr, "from_deg", ang);
      t.target_deg = r.vec2(tr, "to_deg", ang);
      t.step_time_s = r.number(tr, "step_time_s", config::non_negative());
    }
    if (t.kind == "csv") t.csv_file = resolve_path(path, r.text(tr, "file"));
    t.approach_s = r.number_or(tr, "approach_s", config::closed(0.0, 30.0), t.kind == "step" || t.kind == "hold" ? 0.0 : 2.0);
    s.trajectory = t;
  }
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
  if (r.has(root, "sensor_faults")) {
    for (const Node& f : r.list(root, "sensor_faults", 0, SensorState::kMaxFaults)) {
      SensorFault sf;
      const std::string ch = r.choice(f, "channel",
                                      {"theta", "phi", "actuator1", "actuator2", "actuator3", "pressure1", "pressure2",
                                       "pressure3", "force_x", "force_y", "force_z", "torque_x", "torque_y",
                                       "torque_z", "supply"});
      const std::string kind = r.choice(f, "kind", {"dropout", "stuck", "nan", "+inf", "-inf", "spike", "drift"});
      parse_channel(ch, &sf.channel);
      parse_fault_kind(kind, &sf.kind);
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

}  // namespace softankle::sim

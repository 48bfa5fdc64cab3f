#include <algorithm>
#include <cmath>
#include <string>

#include "softankle/config/loader.hpp"
#include "softankle/control/factory.hpp"
#include "softankle/core/error.hpp"
#include "yaml_reader.hpp"

namespace softankle::config {
namespace {

using namespace control;

// ---- sections ---------------------------------------------------------------------------------------------------
void read_velocity(YamlReader& r, const Node& root, VelocityFilterConfig* v) {
  const Node n = r.map(root, "velocity");
  const std::string f = r.choice(n, "filter", {"low-pass", "tracking-differentiator"});
  if (!f.empty()) parse_velocity_filter(f.c_str(), &v->kind);
  v->cutoff_hz = r.number(n, "cutoff_hz", left_open(0.0, 500.0));
}

void read_allocation(YamlReader& r, const Node& root, AllocationConfig* a) {
  const Node n = r.map(root, "allocation");
  a->pretension_n = r.number(n, "pretension_n", closed(0.0, 1000.0));
  const double p_min_bar = r.number(n, "pressure_min_bar", closed(0.0, 9.0));
  const double p_max_bar = r.number(n, "pressure_max_bar", left_open(0.0, 9.0));
  a->pressure_min_pa = bar2pa(p_min_bar);
  a->pressure_max_pa = bar2pa(p_max_bar);
  if (std::isfinite(p_min_bar) && std::isfinite(p_max_bar) && !(p_max_bar > p_min_bar))
    r.problem(n, "pressure_max_bar", "a number > allocation.pressure_min_bar (" + format_number(p_min_bar) +
                                         ")");
  a->min_null_margin = r.number_or(n, "min_null_margin", closed(0.0, 0.5), a->min_null_margin);
  a->max_torque_nm = r.number_or(n, "max_torque_nm", positive(), a->max_torque_nm);
}

// Observer values are read as any finite number: their conditions (xi2 > 0, ...) are gain conditions, reported
// with the others (and listed by gains_check).
void read_observer(YamlReader& r, const Node& n, ObserverConfig* o) {
  o->xi1 = r.vec2(n, "xi1", any_finite());
  o->xi2 = r.vec2(n, "xi2", any_finite());
  o->bound_nm = r.vec2(n, "bound_nm", any_finite());
}

void read_smc(YamlReader& r, const Node& root, bool abs, SmcConfig* c) {
  const Node g = r.map(root, "gains");
  // eq. (47) is checked as gain conditions (so that gains_check can list a violation instead of throwing).
  c->gains.c1 = r.vec2(g, "c1", any_finite());
  c->gains.k1 = r.vec2(g, "k1", any_finite());
  c->gains.h = r.vec2(g, "h", any_finite());
  c->gains.beta = r.vec2(g, "beta", any_finite());
  const Node sw = r.map(root, "switching");
  const std::string f = r.choice(sw, "function", {"sign", "sat", "tanh"});
  if (!f.empty()) parse_switching_function(f.c_str(), &c->switching.function);
  c->switching.boundary_layer = r.vec2(sw, "boundary_layer", any_finite());
  read_velocity(r, root, &c->velocity);
  read_allocation(r, root, &c->allocation);
  if (!abs) return;
  read_observer(r, r.map(root, "observer"), &c->observer);
  const Node a = r.map(root, "adaptive");
  const std::string law = r.choice(a, "law", {"none", "paper", "bounded"});
  if (!law.empty()) parse_adaptive_law(law.c_str(), &c->adaptive.law);
  c->adaptive.gamma = r.number(a, "gamma", any_finite());
  c->adaptive.initial_delta = r.number(a, "initial_delta", any_finite());
  c->adaptive.max_delta = r.number(a, "max_delta", any_finite());
  c->adaptive.dead_zone = r.number(a, "dead_zone", any_finite());
  c->adaptive.leakage = r.number(a, "leakage", any_finite());
  c->adaptive.freeze_when_saturated = r.flag(a, "freeze_when_saturated");
}

void read_pid(YamlReader& r, const Node& root, PidConfig* c) {
  const Node g = r.map(root, "gains");
  c->kp = r.vec2(g, "kp", non_negative());
  c->ki = r.vec2(g, "ki", non_negative());
  c->kd = r.vec2(g, "kd", non_negative());
  c->integral_limit_nm = r.vec2(g, "integral_limit_nm", non_negative());
  c->gravity_compensation = r.flag(root, "gravity_compensation");
  read_velocity(r, root, &c->velocity);
  read_allocation(r, root, &c->allocation);
  c->use_observer = r.has(root, "observer");  // optional: present = used
  if (c->use_observer) read_observer(r, r.map(root, "observer"), &c->observer);
}

void read_actuator_pid(YamlReader& r, const Node& root, ActuatorPidConfig* c) {
  const Node g = r.map(root, "gains");
  constexpr double kBarPerMm = 1e8;  // 1 bar/mm = 1e5 Pa / 1e-3 m
  c->kp = kBarPerMm * r.vec3(g, "kp_bar_per_mm", non_negative());
  c->ki = kBarPerMm * r.vec3(g, "ki_bar_per_mm_s", non_negative());
  c->kd = kBarPerMm * r.vec3(g, "kd_bar_s_per_mm", non_negative());
  c->integral_limit_pa = 1e5 * r.vec3(g, "integral_limit_bar", non_negative());
  read_velocity(r, root, &c->velocity);
  read_allocation(r, root, &c->allocation);
}

/// Reads the whole file into a configuration (problems recorded in r, not thrown).
ControllerConfig parse(YamlReader& r) {
  const Node root = r.root();
  const std::vector<std::string>& kinds = control::controller_kinds();
  const std::string kind = r.choice(root, "controller", kinds);
  if (std::find(kinds.begin(), kinds.end(), kind) == kinds.end()) throw Error(r.problems());  // nothing else can be read meaningfully
  ControllerConfig c = default_controller_config(kind);
  c.oracle = r.flag_or(root, "oracle", false);
  if (kind == "bs-smc" || kind == "abs-smc") {
    read_smc(r, root, kind == "abs-smc", &c.smc);
  } else if (kind == "pid") {
    read_pid(r, root, &c.pid);
  } else {
    read_actuator_pid(r, root, &c.actuator_pid);
  }
  return c;
}

/// Records every violated gain condition (whose inputs were read) as a problem at the gain's key.
void report_conditions(YamlReader& r, const ControllerConfig& c) {
  for (const GainCondition& g : gain_conditions(c)) {
    if (g.holds || !std::isfinite(g.value)) continue;  // NaN: an input already reported as a problem
    if (g.gain == "allocation" || g.gain == "velocity.cutoff_hz" || g.gain == "observer") continue;  // range-checked
    const std::size_t comma = g.gain.find(", ");
    const std::string key = comma == std::string::npos ? g.gain : g.gain.substr(0, comma);
    std::string expected = g.name;
    if (g.gain.rfind("gains.", 0) == 0 && (c.kind == "bs-smc" || c.kind == "abs-smc")) expected += " (paper eq. 47)";
    if (comma != std::string::npos) expected += "; with " + g.gain + " it is " + format_number(g.value, 6);
    r.problem(r.root(), key, expected);
  }
}

}  // namespace

namespace {
control::ControllerConfig read_controller_config(YamlReader& r, const Overrides& overrides) {
  r.apply_overrides(overrides);
  if (!r.loaded()) r.throw_if_problems();
  ControllerConfig c = parse(r);
  report_conditions(r, c);
  r.throw_if_problems();
  return c;
}
}  // namespace

control::ControllerConfig load_controller_config(const std::string& path, const Overrides& overrides) {
  YamlReader r(path);
  return read_controller_config(r, overrides);
}

control::ControllerConfig load_controller_config_text(const std::string& text, const std::string& name,
                                                      const Overrides& overrides) {
  YamlReader r = YamlReader::from_text(text, name);
  return read_controller_config(r, overrides);
}

control::ControllerConfig load_named_controller_config(const std::string& name, const Overrides& overrides) {
  const ControllerName n = parse_controller_name(name);
  const std::string file = config_path("controllers/" + n.file_stem + ".yaml");
  ControllerConfig c = load_controller_config(file, overrides);
  if (c.kind != n.kind) {
    throw Error(Problem{file, "controller", c.kind, "\"" + n.kind + "\" (the file of " + n.file_stem + ")"});
  }
  if (n.law && c.smc.adaptive.law != *n.law) {
    throw Error(Problem{file, "adaptive.law", to_string(c.smc.adaptive.law),
                        std::string(to_string(*n.law)) + " (" + n.file_stem + ")"});
  }
  c.oracle = c.oracle || n.oracle;
  return c;
}

std::vector<control::GainCondition> gains_check(const std::string& path) {
  YamlReader r(path);
  if (!r.loaded()) r.throw_if_problems();
  const ControllerConfig c = parse(r);
  r.throw_if_problems();
  return gain_conditions(c);
}

runtime::ControllerMaker default_controller_maker(const Overrides& overrides) {
  const Overrides own = overrides_of(overrides, "controller");
  return [own](const std::string& name, const std::string& controller_file,
               const sim::RunSetup& setup) -> std::unique_ptr<control::Controller> {
    const ControllerConfig cfg = controller_file.empty() ? load_named_controller_config(name, own)
                                                         : load_controller_config(controller_file, own);
    // An oracle is handed the plant's true robot (with the subject's foot left out: it stays a disturbance).
    const bool oracle = cfg.oracle || parse_controller_name(name).oracle;
    return make_controller(name, cfg, oracle ? setup.truth : setup.nominal);
  };
}

}  // namespace softankle::config

#include "softankle/control/factory.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>
#include <utility>

#include "../config/yaml_reader.hpp"

namespace softankle::control {
namespace {

using config::Node;
using config::YamlReader;

const std::vector<std::string> kKinds = {"bs-smc", "abs-smc", "pid", "actuator-pid"};
constexpr const char* kOracleSuffix = "-oracle";
// Named variants: a kind with its own shipped file (config/controllers/<name>.yaml) and the adaptive law that makes
// it the variant (its default configuration has it, and a configuration without it is refused for it).
struct Variant {
  const char* name;
  const char* kind;
  AdaptiveLaw law;
};
constexpr Variant kVariants[] = {{"abs-smc-bounded", "abs-smc", AdaptiveLaw::kBounded}};

/// The variant of a (suffix-free) name, or nullptr for a kind's own name.
const Variant* find_variant(const std::string& base) {
  for (const Variant& v : kVariants) {
    if (base == v.name) return &v;
  }
  return nullptr;
}

/// The kind of a (suffix-free) name: itself, or the variant's kind.
std::string kind_of(const std::string& base) {
  const Variant* v = find_variant(base);
  return v != nullptr ? v->kind : base;
}

bool has_oracle(const std::string& kind) { return kind == "bs-smc" || kind == "abs-smc"; }


/// Strips "-oracle"; *oracle says whether it was there.
std::string base_name(const std::string& name, bool* oracle) {
  const std::string suffix = kOracleSuffix;
  if (name.size() > suffix.size() && name.compare(name.size() - suffix.size(), suffix.size(), suffix) == 0) {
    *oracle = true;
    return name.substr(0, name.size() - suffix.size());
  }
  *oracle = false;
  return name;
}

bool known_kind(const std::string& kind) { return std::find(kKinds.begin(), kKinds.end(), kind) != kKinds.end(); }

std::string joined_names() {
  std::string s;
  for (const auto& n : controller_names()) s += (s.empty() ? "" : ", ") + n;
  return s;
}

// ---- sections ---------------------------------------------------------------------------------------------------
void read_velocity(YamlReader& r, const Node& root, VelocityFilterConfig* v) {
  const Node n = r.map(root, "velocity");
  const std::string f = r.choice(n, "filter", {"low-pass", "tracking-differentiator"});
  if (!f.empty()) parse_velocity_filter(f.c_str(), &v->kind);
  v->cutoff_hz = r.number(n, "cutoff_hz", config::left_open(0.0, 500.0));
}

void read_allocation(YamlReader& r, const Node& root, AllocationConfig* a) {
  const Node n = r.map(root, "allocation");
  a->pretension_n = r.number(n, "pretension_n", config::closed(0.0, 1000.0));
  const double p_min_bar = r.number(n, "pressure_min_bar", config::closed(0.0, 9.0));
  const double p_max_bar = r.number(n, "pressure_max_bar", config::left_open(0.0, 9.0));
  a->pressure_min_pa = bar2pa(p_min_bar);
  a->pressure_max_pa = bar2pa(p_max_bar);
  if (std::isfinite(p_min_bar) && std::isfinite(p_max_bar) && !(p_max_bar > p_min_bar))
    r.problem(n, "pressure_max_bar", "a number > allocation.pressure_min_bar (" + config::format_number(p_min_bar) +
                                         ")");
  a->min_null_margin = r.number_or(n, "min_null_margin", config::closed(0.0, 0.5), a->min_null_margin);
  a->max_torque_nm = r.number_or(n, "max_torque_nm", config::positive(), a->max_torque_nm);
}

// Observer values are read as any finite number: their conditions (xi2 > 0, ...) are gain conditions, reported
// with the others (and listed by gains_check).
void read_observer(YamlReader& r, const Node& n, ObserverConfig* o) {
  o->xi1 = r.vec2(n, "xi1", config::any_finite());
  o->xi2 = r.vec2(n, "xi2", config::any_finite());
  o->bound_nm = r.vec2(n, "bound_nm", config::any_finite());
}

void read_smc(YamlReader& r, const Node& root, bool abs, SmcConfig* c) {
  const Node g = r.map(root, "gains");
  // eq. (47) is checked as gain conditions (so that gains_check can list a violation instead of throwing).
  c->gains.c1 = r.vec2(g, "c1", config::any_finite());
  c->gains.k1 = r.vec2(g, "k1", config::any_finite());
  c->gains.h = r.vec2(g, "h", config::any_finite());
  c->gains.beta = r.vec2(g, "beta", config::any_finite());
  const Node sw = r.map(root, "switching");
  const std::string f = r.choice(sw, "function", {"sign", "sat", "tanh"});
  if (!f.empty()) parse_switching_function(f.c_str(), &c->switching.function);
  c->switching.boundary_layer = r.vec2(sw, "boundary_layer", config::any_finite());
  read_velocity(r, root, &c->velocity);
  read_allocation(r, root, &c->allocation);
  if (!abs) return;
  read_observer(r, r.map(root, "observer"), &c->observer);
  const Node a = r.map(root, "adaptive");
  const std::string law = r.choice(a, "law", {"none", "paper", "bounded"});
  if (!law.empty()) parse_adaptive_law(law.c_str(), &c->adaptive.law);
  c->adaptive.gamma = r.number(a, "gamma", config::any_finite());
  c->adaptive.initial_delta = r.number(a, "initial_delta", config::any_finite());
  c->adaptive.max_delta = r.number(a, "max_delta", config::any_finite());
  c->adaptive.dead_zone = r.number(a, "dead_zone", config::any_finite());
  c->adaptive.leakage = r.number(a, "leakage", config::any_finite());
  c->adaptive.freeze_when_saturated = r.flag(a, "freeze_when_saturated");
}

void read_pid(YamlReader& r, const Node& root, PidConfig* c) {
  const Node g = r.map(root, "gains");
  c->kp = r.vec2(g, "kp", config::non_negative());
  c->ki = r.vec2(g, "ki", config::non_negative());
  c->kd = r.vec2(g, "kd", config::non_negative());
  c->integral_limit_nm = r.vec2(g, "integral_limit_nm", config::non_negative());
  c->gravity_compensation = r.flag(root, "gravity_compensation");
  read_velocity(r, root, &c->velocity);
  read_allocation(r, root, &c->allocation);
  c->use_observer = r.has(root, "observer");  // optional: present = used
  if (c->use_observer) read_observer(r, r.map(root, "observer"), &c->observer);
}

void read_actuator_pid(YamlReader& r, const Node& root, ActuatorPidConfig* c) {
  const Node g = r.map(root, "gains");
  constexpr double kBarPerMm = 1e8;  // 1 bar/mm = 1e5 Pa / 1e-3 m
  c->kp = kBarPerMm * r.vec3(g, "kp_bar_per_mm", config::non_negative());
  c->ki = kBarPerMm * r.vec3(g, "ki_bar_per_mm_s", config::non_negative());
  c->kd = kBarPerMm * r.vec3(g, "kd_bar_s_per_mm", config::non_negative());
  c->integral_limit_pa = 1e5 * r.vec3(g, "integral_limit_bar", config::non_negative());
  read_velocity(r, root, &c->velocity);
  read_allocation(r, root, &c->allocation);
}

/// Reads the whole file into a configuration (problems recorded in r, not thrown).
ControllerConfig parse(YamlReader& r) {
  const Node root = r.root();
  const std::string kind = r.choice(root, "controller", kKinds);
  if (!known_kind(kind)) throw softankle::Error(r.problems());  // nothing else can be read meaningfully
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
    if (comma != std::string::npos) expected += "; with " + g.gain + " it is " + config::format_number(g.value, 6);
    r.problem(r.root(), key, expected);
  }
}

}  // namespace

std::vector<std::string> controller_names() {
  // Each kind followed by its variants, then the oracle forms of those that have one.
  std::vector<std::string> names;
  for (const std::string& kind : kKinds) {
    names.push_back(kind);
    for (const Variant& v : kVariants) {
      if (kind == v.kind) names.emplace_back(v.name);
    }
  }
  const std::size_t plain = names.size();
  for (std::size_t i = 0; i < plain; ++i) {
    if (has_oracle(kind_of(names[i]))) names.push_back(names[i] + kOracleSuffix);
  }
  return names;
}

ControllerConfig default_controller_config(const std::string& name) {
  bool oracle = false;
  const std::string base = base_name(name, &oracle);
  const std::string kind = kind_of(base);
  if (!known_kind(kind) || (oracle && !has_oracle(kind)))
    throw std::invalid_argument("unknown controller \"" + name + "\"; known: " + joined_names());
  ControllerConfig c;
  c.kind = kind;
  c.oracle = oracle;
  if (const Variant* v = find_variant(base)) c.smc.adaptive.law = v->law;
  return c;
}

ControllerConfig load_controller_config(const std::string& path) {
  YamlReader r(path);
  if (!r.loaded()) r.throw_if_problems();
  ControllerConfig c = parse(r);
  report_conditions(r, c);
  r.throw_if_problems();
  return c;
}

ControllerConfig load_named_controller_config(const std::string& name) {
  bool oracle = false;
  const std::string base = base_name(name, &oracle);
  default_controller_config(name);  // validates the name
  const std::string file = config::config_path("controllers/" + base + ".yaml");
  ControllerConfig c = load_controller_config(file);
  if (c.kind != kind_of(base)) {
    throw softankle::Error(Problem{file, "controller", c.kind, "\"" + kind_of(base) + "\" (the file of " + base + ")"});
  }
  const Variant* v = find_variant(base);
  if (v != nullptr && c.smc.adaptive.law != v->law) {
    throw softankle::Error(Problem{file, "adaptive.law", to_string(c.smc.adaptive.law),
                                   std::string(to_string(v->law)) + " (" + base + ")"});
  }
  c.oracle = c.oracle || oracle;
  return c;
}

std::vector<GainCondition> gain_conditions(const ControllerConfig& c) {
  if (c.kind == "bs-smc") return config_conditions(c.smc, false);
  if (c.kind == "abs-smc") return config_conditions(c.smc, true);
  if (c.kind == "pid") return pid_conditions(c.pid);
  if (c.kind == "actuator-pid") return actuator_pid_conditions(c.actuator_pid);
  throw std::invalid_argument("unknown controller kind \"" + c.kind + "\"; known: " + joined_names());
}

std::vector<GainCondition> gains_check(const std::string& path) {
  YamlReader r(path);
  if (!r.loaded()) r.throw_if_problems();
  const ControllerConfig c = parse(r);
  r.throw_if_problems();
  return gain_conditions(c);
}

std::unique_ptr<Controller> make_controller(const std::string& name, const ControllerConfig& cfg,
                                            const model::RobotParams& model) {
  bool oracle_name = false;
  const std::string kind = kind_of(base_name(name, &oracle_name));
  default_controller_config(name);  // validates the name
  if (cfg.kind != kind)
    throw std::invalid_argument("controller \"" + name + "\" given a configuration for \"" + cfg.kind + "\"");
  const bool oracle = oracle_name || cfg.oracle;
  bool ignored = false;
  const Variant* v = find_variant(base_name(name, &ignored));
  if (v != nullptr && cfg.smc.adaptive.law != v->law)
    throw std::invalid_argument("controller \"" + name + "\" given a configuration whose adaptive law is " +
                                to_string(cfg.smc.adaptive.law) + ", not " + to_string(v->law));
  if (kind == "bs-smc") return std::make_unique<SmcController>(SmcVariant::kBsSmc, cfg.smc, model, oracle);
  if (kind == "abs-smc") return std::make_unique<SmcController>(SmcVariant::kAbsSmc, cfg.smc, model, oracle);
  if (oracle) throw std::invalid_argument("an oracle is defined for bs-smc and abs-smc only, not " + kind);
  if (kind == "pid") return std::make_unique<PidController>(cfg.pid, model);
  return std::make_unique<ActuatorPidController>(cfg.actuator_pid, model);
}

}  // namespace softankle::control

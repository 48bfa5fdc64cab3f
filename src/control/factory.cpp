#include "softankle/control/factory.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>
#include <utility>


namespace softankle::control {
namespace {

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

}  // namespace

const std::vector<std::string>& controller_kinds() { return kKinds; }

ControllerName parse_controller_name(const std::string& name) {
  default_controller_config(name);  // validates the name
  ControllerName n;
  n.file_stem = base_name(name, &n.oracle);
  n.kind = kind_of(n.file_stem);
  if (const Variant* v = find_variant(n.file_stem)) n.law = v->law;
  return n;
}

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

std::vector<GainCondition> gain_conditions(const ControllerConfig& c) {
  if (c.kind == "bs-smc") return config_conditions(c.smc, false);
  if (c.kind == "abs-smc") return config_conditions(c.smc, true);
  if (c.kind == "pid") return pid_conditions(c.pid);
  if (c.kind == "actuator-pid") return actuator_pid_conditions(c.actuator_pid);
  throw std::invalid_argument("unknown controller kind \"" + c.kind + "\"; known: " + joined_names());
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

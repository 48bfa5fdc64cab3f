#pragma once
// Building controllers by name from their configurations (docs/controllers.md); the files
// (config/controllers/<name>.yaml) are read by the configuration layer (config/loader.hpp).
// Names: "bs-smc", "abs-smc", "pid", "actuator-pid", and the references "bs-smc-oracle", "abs-smc-oracle" (the same
// laws handed the TRUE robot: the caller passes the plant's RobotParams and the controller reports itself as an
// oracle). Not real-time: errors are exceptions (std::invalid_argument for names and gains).
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "softankle/control/controller.hpp"
#include "softankle/control/pid.hpp"
#include "softankle/control/smc.hpp"
#include "softankle/model/params.hpp"

namespace softankle::control {

/// The configuration of any controller; only the part of `kind` is used.
struct ControllerConfig {
  std::string kind = "bs-smc";  ///< "bs-smc", "abs-smc", "pid" or "actuator-pid" (the file's `controller:` key)
  bool oracle = false;          ///< the controller is handed the true model: a reference, never the headline
  SmcConfig smc;                ///< bs-smc, abs-smc
  PidConfig pid;                ///< pid
  ActuatorPidConfig actuator_pid;  ///< actuator-pid
};

/// Every name make_controller() accepts.
std::vector<std::string> controller_names();
/// The kinds: "bs-smc", "abs-smc", "pid", "actuator-pid" (a file's `controller:` key).
const std::vector<std::string>& controller_kinds();

/// What a controller name stands for.
struct ControllerName {
  std::string kind;                ///< its kind
  std::string file_stem;           ///< the shipped file it is read from: config/controllers/<file_stem>.yaml
  bool oracle = false;             ///< an "-oracle" name
  std::optional<AdaptiveLaw> law;  ///< the adaptive law a named variant must have (none for a kind's own name)
};
/// Throws std::invalid_argument for an unknown name.
ControllerName parse_controller_name(const std::string& name);
/// The documented defaults of a controller (docs/controllers.md section 7; the shipped files hold the same, which a
/// test checks). They are the structs' member defaults except ABS-SMC's adaptive start, h beta here and 0 (the
/// paper's integral) in AdaptiveConfig. Throws std::invalid_argument for an unknown name.
ControllerConfig default_controller_config(const std::string& name);

/// The conditions on the gains of a configuration (eq. 47 and the rest, see config_conditions), each with its value
/// and whether it holds.
std::vector<GainCondition> gain_conditions(const ControllerConfig& cfg);

/// Builds the controller `name` from `cfg` with the model it is handed (`model`: the nominal robot; for an oracle
/// name, or cfg.oracle, the true robot). Throws std::invalid_argument for an unknown name or a violated condition.
std::unique_ptr<Controller> make_controller(const std::string& name, const ControllerConfig& cfg,
                                            const model::RobotParams& model);

}  // namespace softankle::control

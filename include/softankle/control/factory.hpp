#pragma once
// Building controllers by name from their configuration files (config/controllers/<name>.yaml; docs/controllers.md).
// Names: "bs-smc", "abs-smc", "pid", "actuator-pid", and the references "bs-smc-oracle", "abs-smc-oracle" (the same
// laws handed the TRUE robot: the caller passes the plant's RobotParams and the controller reports itself as an
// oracle). Loading is not real-time: errors are exceptions (softankle::Error for files, std::invalid_argument for
// names and gains).
#include <memory>
#include <string>
#include <vector>

#include "softankle/config/loader.hpp"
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
/// The documented defaults of a controller (docs/controllers.md section 7; the shipped files hold the same, which a
/// test checks). They are the structs' member defaults except ABS-SMC's adaptive start, h beta here and 0 (the
/// paper's integral) in AdaptiveConfig. Throws std::invalid_argument for an unknown name.
ControllerConfig default_controller_config(const std::string& name);

/// Loads a controller file. Every problem of the file at once (softankle::Error): unknown or missing keys,
/// values out of range, and gains that violate the paper's eq. (47) (naming the gain).
ControllerConfig load_controller_config(const std::string& path);
/// config::config_path("controllers/<name>.yaml"); an oracle name loads its base controller's file.
ControllerConfig load_named_controller_config(const std::string& name);

/// The conditions on the gains of a controller file (eq. 47 and the rest, see config_conditions), each with its
/// value and whether it holds; for `softankle gains-check FILE`. A file that cannot be read or has other problems
/// throws softankle::Error; violated gain conditions do not throw, they are in the list.
std::vector<GainCondition> gains_check(const std::string& path);
/// The same for a configuration in memory.
std::vector<GainCondition> gain_conditions(const ControllerConfig& cfg);

/// Builds the controller `name` from `cfg` with the model it is handed (`model`: the nominal robot; for an oracle
/// name, or cfg.oracle, the true robot). Throws std::invalid_argument for an unknown name or a violated condition.
std::unique_ptr<Controller> make_controller(const std::string& name, const ControllerConfig& cfg,
                                            const model::RobotParams& model);

}  // namespace softankle::control

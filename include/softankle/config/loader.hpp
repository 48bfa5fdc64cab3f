#pragma once
// Loading and validating configuration files (YAML) into the plain parameter structs. One loader, every problem
// of a file reported at once: file, key, value and the accepted range. Exceptions only here, never in the loop.
#include <stdexcept>
#include <string>
#include <vector>

#include "softankle/config/overrides.hpp"
#include "softankle/control/factory.hpp"
#include "softankle/core/error.hpp"
#include "softankle/model/params.hpp"
#include "softankle/model/subject.hpp"
#include "softankle/runtime/scenario_run.hpp"
#include "softankle/sim/scenario.hpp"

namespace softankle::config {

/// Every loader throws softankle::Error (core/error.hpp) with every problem of the file at once. Each takes the
/// document's own overrides (config/overrides.hpp: keys without the document's name), applied before it is read.
/// The *_text forms read YAML (or JSON) text as if it were the file `name` (Python's dicts, embedded documents).

/// The directory of the shipped configuration: $SOFTANKLE_CONFIG_DIR if set and not empty (taken as it is, so a
/// wrong directory fails loudly when a file is loaded from it), else the source tree's config/ if it exists, else
/// ../share/softankle/config next to the running executable (docs/configuration.md).
std::string default_config_dir();
/// default_config_dir() + "/" + name.
std::string config_path(const std::string& name);

/// config/robot.yaml: geometry, mass properties, muscles, valves, sensors, unmodelled effects, integrator.
model::RobotParams load_robot(const std::string& path, const Overrides& overrides = {});
model::RobotParams load_robot_text(const std::string& text, const std::string& name,
                                   const Overrides& overrides = {});

struct SubjectsConfig {
  model::ImpedanceRanges ranges;
  std::vector<model::Subject> subjects;  ///< as listed in the file, impedance not yet drawn
};
/// config/subjects.yaml: the five subjects of the paper's Table 3 and the impedance ranges.
SubjectsConfig load_subjects(const std::string& path, const Overrides& overrides = {});
SubjectsConfig load_subjects_text(const std::string& text, const std::string& name,
                                  const Overrides& overrides = {});

/// config/truth.yaml: how the plant's true robot differs from the nominal one.
model::TruthOffsets load_truth(const std::string& path, const Overrides& overrides = {});
model::TruthOffsets load_truth_text(const std::string& text, const std::string& name,
                                    const Overrides& overrides = {});

/// A scenario file (docs/scenarios.md), validated: throws softankle::Error listing every problem.
sim::Scenario load_scenario(const std::string& path, const Overrides& overrides = {});
/// Relative file names in the text are taken from the working directory.
sim::Scenario load_scenario_text(const std::string& text, const std::string& name, const Overrides& overrides = {});

/// Resolves the scenario's files (robot, truth, subjects; the shipped ones by default) and builds the nominal and the
/// true robot and the subject (its impedance drawn from the seed). `overrides` are a run's whole set (the
/// "robot.", "truth." and "subjects." ones are applied to those files). Throws softankle::Error.
sim::RunSetup prepare_run(const sim::Scenario& scenario, const Overrides& overrides = {});

/// A controller file (config/controllers/*.yaml). Every problem of the file at once (softankle::Error): unknown or
/// missing keys, values out of range, and gains that violate the paper's eq. (47) (naming the gain).
control::ControllerConfig load_controller_config(const std::string& path, const Overrides& overrides = {});
control::ControllerConfig load_controller_config_text(const std::string& text, const std::string& name,
                                                      const Overrides& overrides = {});
/// config_path("controllers/<name>.yaml"); an oracle name loads its base controller's file, a variant's file must
/// have the variant's adaptive law.
control::ControllerConfig load_named_controller_config(const std::string& name, const Overrides& overrides = {});
/// The conditions on the gains of a controller file, each with its value and whether it holds; for `softankle
/// gains-check FILE`. A file that cannot be read or has other problems throws softankle::Error; violated gain
/// conditions do not throw, they are in the list.
std::vector<control::GainCondition> gains_check(const std::string& path);

/// The controller maker of every command: the shipped configuration of a name (or `controller_file`), the run's
/// nominal robot (the true one for an oracle); the "controller." overrides of `overrides` applied to its file.
runtime::ControllerMaker default_controller_maker(const Overrides& overrides = {});

}  // namespace softankle::config

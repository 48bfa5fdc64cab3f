#pragma once
// Changing one value of a configuration document without editing its file (docs/configuration.md, "Overrides"):
// `softankle simulate --set truth.mass_scale=1.3`, `softankle.simulate(..., overrides={...})` in Python. An override
// names the document and a dotted path in it; its value is YAML text. It is applied to the parsed document before
// the loader reads it, so a bad value gets the same validation and the same message as in the file.
#include <string>
#include <vector>

namespace softankle::config {

/// One changed value: `key` is "<document>.<path>" ("truth.mass_scale", "controller.gains.k1",
/// "robot.valve.time_constant_s[2]", "scenario.trajectory.frequency_hz"), `value` YAML text ("1.3", "[1, 2]").
struct Override {
  std::string key;
  std::string value;
};
using Overrides = std::vector<Override>;

/// The documents an override can address: "scenario", "robot", "truth", "subjects", "controller".
const std::vector<std::string>& override_documents();

/// "KEY=VALUE" (the command line's form); throws softankle::Error when there is no '=' or no key.
Override parse_override(const std::string& text);

/// Throws softankle::Error naming every override whose key does not start with a known document followed by a path.
void check_overrides(const Overrides& all);

/// The overrides of one document, in order, the document's name removed ("truth.mass_scale" -> "mass_scale").
Overrides overrides_of(const Overrides& all, const std::string& document);

}  // namespace softankle::config

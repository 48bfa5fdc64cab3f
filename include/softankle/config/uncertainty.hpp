#pragma once
// Sampled parameters and the robot's uncertain parameters (config/uncertainty.yaml, docs/calibration.md).
// A sampled parameter is an override key (config/overrides.hpp) with a range, drawn uniformly in the value or in its
// logarithm. config/uncertainty.yaml lists the robot's unknowns this way, each with its range's source: `softankle
// calibrate` draws from them, and a study's sample takes them with `sample.uncertainty` (studies/robustness.yaml), so
// that the calibration and the robustness study share one set of ranges.
#include <string>
#include <vector>

namespace softankle::config {

struct SampledParameter {
  std::string key;          ///< e.g. "truth.mass_scale"
  double from = 0.0, to = 1.0;
  bool log_scale = false;   ///< `scale: log`: uniform in log(value) (from > 0)
  int repeat = 1;           ///< > 1: the value is a list of that many equal numbers ("[v, v]": both axes)
  std::string unit;         ///< as documented ("-" for a ratio)
  std::string source;       ///< why this range (datasheet, literature, physics); required in an uncertainty file
  /// The value at unit-cube coordinate u in [0, 1]: from + u (to - from), or the same in log(value).
  double at(double u) const noexcept;
  /// The override's YAML text for value v ("1.2", or "[1.2, 1.2]" when repeat is 2).
  std::string text(double v) const;
};

/// Reads and validates an uncertainty file (`parameters:` a list of {key, from, to, scale, repeat, unit, source});
/// throws softankle::Error listing every problem (file, key, value, accepted range).
std::vector<SampledParameter> load_uncertainty(const std::string& path);

/// The shipped one: default_config_dir()/uncertainty.yaml.
std::string default_uncertainty_file();

}  // namespace softankle::config

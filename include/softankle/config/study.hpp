#pragma once
// A study file (studies/*.yaml, docs/studies.md): scenarios x controllers x parameter values x seeds, each task one
// closed-loop run on the simulated robot. The parameters are overrides (config/overrides.hpp) by their paths, with
// values as lists, as ranges on a grid (every combination), or sampled (random or Latin hypercube, fixed seed).
#include <cstdint>
#include <string>
#include <vector>

#include "softankle/config/uncertainty.hpp"

namespace softankle::config {

/// One axis of the grid: an override key and its values, each as YAML text.
struct StudyAxis {
  std::string key;                   ///< "controller.gains.k1", "truth.mass_scale", ...
  std::vector<std::string> values;   ///< YAML text: "1.2", "[6, 6]"
  /// Varies with the axis before it (a `keys:` entry's second and later keys): it takes that axis' value index and
  /// adds no combinations; its values are as many.
  bool linked = false;
};

struct StudySpec {
  std::string name, description;
  std::string file;                        ///< the study file ("" for one built in code)
  std::string text;                        ///< its content as read (stored with the results)
  std::vector<std::string> scenarios;      ///< scenario files, resolved
  std::vector<std::string> controllers;
  std::vector<std::uint64_t> seeds;
  std::vector<StudyAxis> grid;             ///< every combination, the first axis outermost (linked axes: one)
  std::string sample_method = "none";      ///< "none", "random", "latin-hypercube", "sobol"
  int sample_count = 0;
  std::uint64_t sample_seed = 1;
  /// `sample.uncertainty`'s parameters (when given) first, then `sample.parameters`.
  std::vector<SampledParameter> sampled;
  std::string uncertainty_file;            ///< `sample.uncertainty`, resolved ("" when not given)
  std::vector<std::string> metrics;        ///< metric names of a run's summary to keep; empty: all
  bool keep_logs = false;                  ///< `logs: true`: each task also writes its per-cycle log (DIR/logs/)
  /// Tasks: scenarios x controllers x grid combinations x samples (1 without sampling) x seeds.
  std::size_t task_count() const noexcept;
};

/// Reads and validates a study file; throws softankle::Error listing every problem (file, key, value, accepted range).
/// Scenario names without a path are the shipped ones (scenarios/<name>.yaml); paths are taken from the study file's
/// folder. The controllers must be known names; the override keys must name a document (overrides.hpp); their values
/// are checked when a task runs (a bad value fails that task with the loader's message).
StudySpec load_study(const std::string& path);

/// scenarios/ beside the shipped configuration (default_config_dir()/../scenarios).
std::string default_scenario_dir();

/// studies/ beside the shipped configuration: the shipped study files (robustness.yaml, gains-grid.yaml, ...).
std::string default_study_dir();

}  // namespace softankle::config

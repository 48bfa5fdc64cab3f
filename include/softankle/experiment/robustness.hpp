#pragma once
// `softankle robustness`: a study preset (studies/robustness.yaml, docs/studies.md "Robustness") that runs each
// controller over sampled true robots and patients × seeds, then reads the runs as the paper's Table 7 reads them:
// for each sampled robot and seed, the figures without a subject (the scenarios without one) and with subjects (the
// worst over the subject scenarios and both axes). Their distributions per controller, the share of runs the
// supervisor stopped and by which rule, and the worst case of each figure with the parameters behind it.
#include <array>
#include <cstddef>
#include <map>
#include <string>
#include <vector>

#include "softankle/experiment/study_report.hpp"

namespace softankle::experiment {

/// Table 7's six figures, in its column order.
inline constexpr std::array<const char*, 6> kTable7Figures{"no_subject_me_pct",   "no_subject_ae_pct",
                                                            "no_subject_rmsd_deg", "with_subject_me_pct",
                                                            "with_subject_ae_pct", "with_subject_rmsd_deg"};

/// One sampled robot and seed of one controller: its Table 7 figures (NaN where the study has no such scenario).
struct RobustnessCase {
  std::string controller;
  std::uint64_t seed = 0;
  config::Overrides parameters;       ///< the sampled (and grid) values
  std::array<double, 6> figures{};    ///< kTable7Figures
  std::size_t runs = 0, stopped = 0;  ///< runs of this case; those the supervisor stopped
};

struct RobustnessFigure {
  Distribution distribution;
  std::size_t worst = 0;  ///< index into RobustnessController::cases of the largest value
};

struct RobustnessController {
  std::string controller;
  std::vector<RobustnessCase> cases;
  std::array<RobustnessFigure, 6> figures;
  std::size_t runs = 0, stopped = 0, failed = 0;
  std::size_t unevaluated = 0;  ///< cases with a run stopped before its evaluated window (no figures for that half)
  std::map<std::string, std::size_t> stop_rules;  ///< rule -> runs it stopped
};

struct RobustnessResult {
  std::string study;                       ///< its name
  std::size_t tasks = 0, with_results = 0;
  std::vector<RobustnessController> controllers;
};

/// Table 7 read from a study's table. The study must keep angle_me_deg, angle_ae_deg, angle_rmsd_deg,
/// desired_range_deg and samples (or every metric); throws softankle::Error naming what is missing.
RobustnessResult robustness_of(const StudyTable& table);

struct RobustnessFiles {
  std::string page, json;
  std::string json_text;              ///< robustness.json's content
  std::vector<std::string> figures;   ///< relative to DIR
  std::vector<std::string> warnings;
};

/// DIR/robustness.md, DIR/robustness.json and DIR/figures/robustness.png (histograms of the six figures per
/// controller). Throws softankle::Error when a file cannot be written; a figure gnuplot cannot draw is a warning.
RobustnessFiles write_robustness(const RobustnessResult& r, const std::string& dir);

}  // namespace softankle::experiment

#pragma once
// `softankle study report DIR`: a study's results read back from DIR/study.db, drawn and summarised. Each metric
// against each varied parameter (one PNG per metric and parameter, a series per controller and scenario), a histogram
// of each metric when the study samples its parameters, and a Markdown page: the distribution of every metric per
// controller and scenario, the rank correlation of each metric with each parameter, the supervisor's stops and the
// failed tasks. Not real-time; gnuplot (Debian's gnuplot-nox) draws the figures.
#include <cstddef>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "softankle/config/study.hpp"
#include "softankle/experiment/study.hpp"

namespace softankle::experiment {

/// One task's row of DIR/study.db.
struct StudyRow {
  std::size_t task = 0;
  std::string status, error;
  bool completed = false;
  std::string supervisor_state, supervisor_rule;
  std::map<std::string, double> metrics;   ///< the kept metric columns present ("angle_rmsd_deg[0]")
};

/// A study's definition, its tasks and the rows it has results for (by task index).
struct StudyTable {
  config::StudySpec spec;
  std::vector<StudyTask> tasks;
  std::vector<StudyRow> rows;
  std::vector<std::string> metric_columns;   ///< the kept metric columns, in results.csv's order
};

/// Reads DIR/study.db (the study file it names must be unchanged: recorded_study). Throws softankle::Error.
StudyTable read_study_table(const std::string& dir);

/// Median, 5th and 95th percentile (linear interpolation between order statistics), extremes; of the finite values.
struct Distribution {
  std::size_t n = 0;
  double median = 0.0, p05 = 0.0, p95 = 0.0, min = 0.0, max = 0.0, mean = 0.0;
};
Distribution distribution(std::vector<double> values);

/// The number an override's value stands for: a number ("1.2") or a list of equal numbers ("[6, 6]"); none for any
/// other value (a list of different numbers, text).
std::optional<double> parameter_number(const std::string& value);

/// Spearman's rank correlation of two equally long samples (ties get their mean rank); NaN when either is constant
/// or there are fewer than 3 pairs.
double rank_correlation(const std::vector<double>& x, const std::vector<double>& y);

struct StudyReportOptions {
  std::string out_dir;   ///< "" = DIR/report
  unsigned jobs = 0;     ///< gnuplot processes at once; 0 = the available cores
};

struct StudyReportOutcome {
  std::string page;                   ///< report.md
  std::vector<std::string> figures;   ///< the PNGs drawn (relative to the report's folder)
  std::vector<std::string> warnings;  ///< figures that could not be drawn, and why
  std::size_t rows = 0;               ///< tasks with results
};

/// Writes the report of the study in DIR. Throws softankle::Error for a folder without a study or a file that cannot
/// be written; a figure gnuplot cannot draw is a warning.
StudyReportOutcome write_study_report(const std::string& dir, const StudyReportOptions& options = {});

}  // namespace softankle::experiment

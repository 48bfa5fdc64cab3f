#pragma once
// Internal to the experiment layer: which runs a reproduction holds, for its report (report.cpp) and its summary
// (report_json.cpp).
#include <string>
#include <vector>

#include "softankle/experiment/reproduce.hpp"

namespace softankle::experiment::detail {

/// The experiment was asked for.
bool has(const ReproduceResult& r, Experiment e);
/// The sine-with-subject runs of controller c, in the order of the subjects asked for.
std::vector<const RunRecord*> subject_runs(const ReproduceResult& r, const std::string& c);

}  // namespace softankle::experiment::detail

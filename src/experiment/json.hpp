#pragma once
// Internal to the experiment layer: the JSON form of its result structs (nlohmann::json's to_json, one per struct,
// defined in json.cpp), shared by simulate, run, the reproduction's summary and the sweep.
// nlohmann::json writes a non-finite number as null.
#include <nlohmann/json.hpp>

#include "softankle/experiment/metrics.hpp"
#include "softankle/experiment/reproduce.hpp"
#include "softankle/experiment/simulate.hpp"

namespace softankle::experiment {

/// A time that may be absent (-1): a number or null.
inline nlohmann::json optional_time(double t_s) { return t_s >= 0.0 ? nlohmann::json(t_s) : nlohmann::json(nullptr); }

void to_json(nlohmann::json& j, const SupervisorOutcome& s);
/// The error figures (the sample count and the window are the caller's to add where it reports them).
void to_json(nlohmann::json& j, const TrackingMetrics& m);
void to_json(nlohmann::json& j, const PercentMetrics& p);
/// The actuators' step metrics (in mm, with the band) and, under "angle", the angles' (in deg).
void to_json(nlohmann::json& j, const StepResult& s);
void to_json(nlohmann::json& j, const PhaseResult& p);
/// The means over the three valves.
void to_json(nlohmann::json& j, const ChatteringIndex& c);
void to_json(nlohmann::json& j, const SweepPoint& p);
void to_json(nlohmann::json& j, const SweepResult& s);
/// A run's entry in the summary's list of runs.
void to_json(nlohmann::json& j, const RunRecord& run);

}  // namespace softankle::experiment

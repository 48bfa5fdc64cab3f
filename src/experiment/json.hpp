#pragma once
// Internal to the experiment layer: the JSON form of its result structs (nlohmann::json's to_json, one per struct),
// shared by simulate, run and the reproduction's summary.
#include <nlohmann/json.hpp>

#include "softankle/experiment/metrics.hpp"
#include "softankle/experiment/simulate.hpp"

namespace softankle::experiment {

/// A time that may be absent (-1): a number or null.
inline nlohmann::json optional_time(double t_s) { return t_s >= 0.0 ? nlohmann::json(t_s) : nlohmann::json(nullptr); }

void to_json(nlohmann::json& j, const SupervisorOutcome& s);
void to_json(nlohmann::json& j, const TrackingMetrics& m);

}  // namespace softankle::experiment

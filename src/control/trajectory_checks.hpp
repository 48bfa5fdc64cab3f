#pragma once
// Internal (not installed): the parameter checks of the trajectory kinds, of sampled data and of the CSV reader's
// options (each throws one Error naming every bad field), and the short number forms their messages use.
#include <string>
#include <vector>

#include "softankle/control/trajectory.hpp"

namespace softankle::control::detail {

/// Short number for messages: up to 6 significant digits.
std::string num(double x);
/// An angle [rad] as num() of its degrees.
std::string deg(double rad);
/// "(theta, phi) deg".
std::string pose_deg(const Vec2& q);

inline constexpr const char* kAxisName[2] = {"theta", "phi"};

// Each throws Error with one Problem per bad field ("HoldParams.duration_s", ...).
void check_params(const HoldParams& p);
void check_params(const StepParams& p);
void check_params(const SineParams& p);
void check_params(const PaperSineParams& p);
void check_params(const AxisExerciseParams& p);
void check_params(const CircumductionParams& p);
/// Times and poses of sampled data: as many of each, at least 2, finite, times strictly increasing.
void check_samples(const std::vector<double>& t_s, const std::vector<Vec2>& q_rad);
/// An approach's start pose (finite) and length (>= 0).
void check_approach(const Vec2& start_rad, double T_approach_s);
void check_params(const CsvOptions& o);
void check_params(const MotionLimits& limits);

}  // namespace softankle::control::detail

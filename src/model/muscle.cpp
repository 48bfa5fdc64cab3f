#include "softankle/model/muscle.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace softankle::model {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

}  // namespace

double muscle_pressure(const MuscleParams& m, double force_n, double contraction) noexcept {
  double slope = 0.0;
  double offset = 0.0;
  muscle_affine(m, contraction, &slope, &offset);
  if (!(slope > 0.0)) return kNaN;
  return (force_n - offset) / slope;
}

double muscle_max_force(const MuscleParams& m, double contraction) noexcept {
  const double f = muscle_force(m, m.max_pressure_pa, contraction);
  if (std::isnan(f)) return f;
  return std::min(f, m.rated_force_n);
}

bool parse_muscle_model(const std::string& name, MuscleModelKind* out) {
  MuscleModelKind k{};
  if (name == "sarosi") {
    k = MuscleModelKind::kSarosi;
  } else if (name == "tondu-lopez") {
    k = MuscleModelKind::kTonduLopez;
  } else if (name == "chou-hannaford") {
    k = MuscleModelKind::kChouHannaford;
  } else {
    return false;
  }
  if (out != nullptr) *out = k;
  return true;
}

const char* to_string(MuscleModelKind k) noexcept {
  switch (k) {
    case MuscleModelKind::kSarosi:
      return "sarosi";
    case MuscleModelKind::kTonduLopez:
      return "tondu-lopez";
    case MuscleModelKind::kChouHannaford:
      return "chou-hannaford";
  }
  return "unknown";
}

}  // namespace softankle::model

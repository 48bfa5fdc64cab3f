// libFuzzer harness: the bytes as a trajectory CSV, through Trajectory::from_csv_text() with the default checks,
// then evaluated at its ends. A refused file is a softankle::Error; anything else escaping, a crash or a sanitizer
// report is a finding.
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <string_view>

#include "softankle/control/trajectory.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using softankle::control::Trajectory;
  try {
    const Trajectory t = Trajectory::from_csv_text(std::string_view(reinterpret_cast<const char*>(data), size),
                                                   "fuzz.csv", softankle::model::RangeOfMotion{});
    const auto a = t.evaluate(0.0);
    const auto b = t.evaluate(1e9);
    if (!std::isfinite(a.q[0]) || !std::isfinite(b.q[1])) std::abort();
  } catch (const softankle::Error&) {
  }
  return 0;
}

// libFuzzer harness: the bytes as config/uncertainty.yaml (the robot's uncertain parameters and their ranges),
// through the loader (file checks, YAML, every entry's key, range, scale and source), then every parameter drawn at
// both ends and the middle of its range. A refused file is a softankle::Error; anything else escaping, a crash or a
// sanitizer report is a finding.
#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdlib>

#include "fuzz_file.hpp"
#include "softankle/config/uncertainty.hpp"
#include "softankle/core/error.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  try {
    const auto ps = softankle::config::load_uncertainty(softankle::fuzz::yaml_file().write(data, size));
    for (const auto& p : ps) {
      for (const double u : {0.0, 0.5, 1.0}) {
        const double v = p.at(u);
        // A range the loader accepted draws inside itself (a log scale only from a positive start).
        const double slack = 1e-9 * std::max(std::abs(p.from), std::abs(p.to));
        if (!(v >= p.from - slack && v <= p.to + slack)) std::abort();
        (void)p.text(v);
      }
    }
  } catch (const softankle::Error&) {
  }
  return 0;
}

// libFuzzer harness: the bytes as a study file (docs/studies.md), through load_study(), then the tasks expanded
// (grid, samples) when there are at most 10 000 of them. A refused file is a softankle::Error; anything else
// escaping, a crash or a sanitizer report is a finding.
#include <cstddef>
#include <cstdint>

#include "fuzz_file.hpp"
#include "softankle/config/study.hpp"
#include "softankle/core/error.hpp"
#include "softankle/experiment/study.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  try {
    const auto spec = softankle::config::load_study(softankle::fuzz::yaml_file().write(data, size));
    if (spec.task_count() <= 10000) (void)softankle::experiment::expand_study(spec);
  } catch (const softankle::Error&) {
  }
  return 0;
}

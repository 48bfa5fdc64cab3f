// libFuzzer harness: the bytes as a scenario file, through load_scenario(). A refused file is a softankle::Error;
// anything else escaping, a crash or a sanitizer report is a finding.
#include <cstddef>
#include <cstdint>

#include "fuzz_file.hpp"
#include "softankle/config/loader.hpp"
#include "softankle/sim/scenario.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  try {
    (void)softankle::config::load_scenario(softankle::fuzz::yaml_file().write(data, size));
  } catch (const softankle::Error&) {
  }
  return 0;
}

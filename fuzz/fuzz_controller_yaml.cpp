// libFuzzer harness: the bytes as a controller file (config/controllers/*.yaml), through load_controller_config()
// and gains_check(). A refused file is a softankle::Error; anything else escaping, a crash or a sanitizer report is a
// finding.
#include <cstddef>
#include <cstdint>

#include "fuzz_file.hpp"
#include "softankle/config/loader.hpp"
#include "softankle/control/factory.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string& path = softankle::fuzz::yaml_file().write(data, size);
  try {
    (void)softankle::config::load_controller_config(path);
  } catch (const softankle::Error&) {
  }
  try {
    (void)softankle::config::gains_check(path);
  } catch (const softankle::Error&) {
  }
  return 0;
}

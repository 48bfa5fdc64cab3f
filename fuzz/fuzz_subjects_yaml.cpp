// libFuzzer harness: the bytes as config/subjects.yaml, through the loader (file checks, YAML, every key's range).
// A refused file is a softankle::Error; anything else escaping the loader, a crash or a sanitizer report is a finding.
#include <cstddef>
#include <cstdint>

#include "fuzz_file.hpp"
#include "softankle/config/loader.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  try {
    (void)softankle::config::load_subjects(softankle::fuzz::yaml_file().write(data, size));
  } catch (const softankle::Error&) {
  }
  return 0;
}

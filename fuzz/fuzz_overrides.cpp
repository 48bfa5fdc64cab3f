// libFuzzer harness: the bytes as overrides (config/overrides.hpp) of the shipped robot and truth files, one per line
// as KEY=VALUE, through parse_override(), check_overrides() and the loaders (the path walker, the YAML values, the
// validation of what they set). A refused override is a softankle::Error; anything else escaping, a crash or a
// sanitizer report is a finding.
#include <cstddef>
#include <cstdint>
#include <string>

#include "softankle/config/loader.hpp"
#include "softankle/config/overrides.hpp"
#include "softankle/core/error.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace softankle::config;
  static const std::string robot = config_path("robot.yaml"), truth = config_path("truth.yaml");
  const std::string text(reinterpret_cast<const char*>(data), size);
  Overrides all;
  std::size_t at = 0;
  while (at <= text.size() && all.size() < 16) {
    const std::size_t end = text.find('\n', at);
    const std::string line = text.substr(at, end == std::string::npos ? std::string::npos : end - at);
    try {
      if (!line.empty()) all.push_back(parse_override(line));
    } catch (const softankle::Error&) {
    }
    if (end == std::string::npos) break;
    at = end + 1;
  }
  try {
    check_overrides(all);
    (void)load_robot(robot, overrides_of(all, "robot"));
    (void)load_truth(truth, overrides_of(all, "truth"));
  } catch (const softankle::Error&) {
  }
  return 0;
}

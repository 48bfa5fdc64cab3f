#pragma once
// Small files for tests: write a text and read one back whole.
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

namespace softankle::test {

/// Writes `text` to `p` (replacing it) and returns the path as a string.
inline std::string write_text(const std::filesystem::path& p, const std::string& text) {
  std::ofstream(p) << text;
  return p.string();
}

/// The whole content of `p` ("" when it cannot be read).
inline std::string read_text(const std::filesystem::path& p) {
  std::ifstream in(p);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

}  // namespace softankle::test

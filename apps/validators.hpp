#pragma once
// The one check every numeric command-line option carries: a finite number. CLI11 reads numbers with strtold and
// its Range compares with < and >, so NaN ("nan") passes every range and "inf" or 1e999 (infinite as a double)
// pass one-sided ones. This validator refuses them with the option's name and the value as given (exit code 2);
// text that is no number at all is left to CLI11's own conversion error.
#include <CLI/CLI.hpp>
#include <charconv>
#include <cmath>
#include <cstdlib>
#include <limits>
#include <string>

#include "softankle/core/error.hpp"

namespace softankle::apps {

inline std::string finite_number_check(std::string& text) {
  char* end = nullptr;
  const long double v = std::strtold(text.c_str(), &end);  // as CLI11 reads it
  if (end == text.c_str()) return {};                      // not a number: CLI11 says so
  const long double max = std::numeric_limits<double>::max();
  if (!(-max <= v && v <= max)) return "value " + text + " is not a finite number (NaN and infinities are refused)";
  return {};
}

/// ->check(kFiniteNumber) on every numeric option (before its range).
inline const CLI::Validator kFiniteNumber{finite_number_check, "FINITE", "finite number"};

/// --cpu N of the real-time commands (run, session run, console): the help text shared by all three. The value is
/// checked by runtime::check_loop_cpu() (exit 2 naming the CPUs this process may use).
inline constexpr const char* kCpuHelp =
    "real time: the loop's thread alone on this CPU, the command's other threads (log writer, web server) kept off "
    "it; keep other programs (a browser) off it too, e.g. taskset or isolcpus (docs/runtime.md)";

/// ->transform(kListItem) on a comma-list option (->delimiter(',')), after its ->transform(CLI::IsMember(...)) (CLI11
/// runs the transform added last first): an empty item is named as such rather than as a value not in the set.
inline std::string list_item_check(std::string& text) {
  return text.empty() ? "an empty item; give a comma-separated list" : std::string();
}
inline const CLI::Validator kListItem{list_item_check, "", "list item"};

/// --part I/C (what a Slurm array task of calibrate or reproduce --uncertainty runs): the two numbers, or an Error
/// naming the option. I < C is the command's own check.
inline void parse_part(const std::string& text, std::size_t* part, std::size_t* parts) {
  const auto slash = text.find('/');
  const char* b = text.data();
  const char* e = b + text.size();
  const bool ok = slash != std::string::npos && std::from_chars(b, b + slash, *part).ptr == b + slash &&
                  std::from_chars(b + slash + 1, e, *parts).ptr == e && *parts > 0;
  if (!ok) throw Error(Problem{"", "--part", text, "I/C, two whole numbers (I < C)"});
}

}  // namespace softankle::apps

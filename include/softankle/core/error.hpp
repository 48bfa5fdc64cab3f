#pragma once
// The one error type of softankle (docs/architecture.md): every bad input (a configuration file, a scenario, a
// trajectory file, a command-line value, an option of an experiment) and every failure to read or write a file is
// thrown as an Error carrying one Problem per thing that is wrong, each naming where (file, line, key), the value as
// written, what is wrong and what is accepted. Thrown while setting a run up, never inside the loop.
#include <stdexcept>
#include <string>
#include <vector>

namespace softankle {

/// One thing that is wrong.
struct Problem {
  std::string file{};    ///< the file (or the name of the input) it is in; "" when not tied to a file
  std::string key{};     ///< dotted key or column or option, e.g. "valve.time_constant_s[2]", "theta_deg", "--rate"
  std::string value{};   ///< the offending value as written ("" if missing)
  std::string expected{};  ///< what is accepted, e.g. "a number in [0.001, 1]" ("" when nothing is to be said)
  int line = 0;          ///< 1-based line (or CSV row) of the value; 0 if unknown
  std::string issue{};   ///< what is wrong when that is more than "not what is accepted", e.g. "not a number"
  /// "file:line: key = value: issue; expected <expected>", the parts that are empty left out; "key is missing"
  /// when a key has no value and no issue; "file:line: value: ..." for a problem of a whole input (no key).
  std::string message() const;
};

/// Thrown with every problem found at once. what() joins the first 20 messages, one per line, and says how many
/// more there are.
class Error : public std::runtime_error {
 public:
  explicit Error(std::vector<Problem> problems);
  explicit Error(Problem problem);
  /// A problem that is only a sentence (issue = message).
  explicit Error(const std::string& message);
  const std::vector<Problem>& problems() const noexcept { return problems_; }

 private:
  std::vector<Problem> problems_;
};

/// The messages of `problems`, one per line: the first `max_listed`, then "... and N more".
std::string join_messages(const std::vector<Problem>& problems, std::size_t max_listed = 20);

}  // namespace softankle
